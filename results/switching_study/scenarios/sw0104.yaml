name: sw0104
description: a->m on gap_below, K = 2
initial:
  ego_v0_m_s: 14.05
nvs:
- lane: 1
  offset_m: -13.57
  v0_m_s: 8.26
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 6.3
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -41.83
  v0_m_s: 8.0
  q:
  - 1.0
  - 0.0
  - 0.0
