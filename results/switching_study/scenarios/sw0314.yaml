name: sw0314
description: s->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 9.23
nvs:
- lane: 1
  offset_m: 13.32
  v0_m_s: 13.91
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.7
    model: aggressive
