name: sw0319
description: a->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 15.72
nvs:
- lane: 1
  offset_m: 11.73
  v0_m_s: 15.49
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 4.2
    model: aggressive
