name: sw0248
description: a->m on gap_below, K = 2
initial:
  ego_v0_m_s: 15.92
nvs:
- lane: 1
  offset_m: -13.89
  v0_m_s: 8.47
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 6.6
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -38.48
  v0_m_s: 8.0
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
