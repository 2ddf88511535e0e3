name: sw0101
description: v->m on gap_below, K = 2
initial:
  ego_v0_m_s: 15.79
nvs:
- lane: 1
  offset_m: -15.2
  v0_m_s: 9.03
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 8.7
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -33.02
  v0_m_s: 9.16
  q:
  - 0.0
  - 0.0
  - 1.0
