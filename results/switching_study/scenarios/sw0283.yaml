name: sw0283
description: a->v on gap_below, K = 2
initial:
  ego_v0_m_s: 13.31
nvs:
- lane: 1
  offset_m: -14.61
  v0_m_s: 11.67
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 7.2
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -39.25
  v0_m_s: 11.88
  q:
  - 0.0
  - 1.0
  - 0.0
