name: sw0318
description: a->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 13.6
nvs:
- lane: 1
  offset_m: 17.0
  v0_m_s: 8.25
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 10.5
    model: aggressive
