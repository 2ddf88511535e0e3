name: sw0032
description: a->m on gap_below, K = 1
initial:
  ego_v0_m_s: 10.09
nvs:
- lane: 1
  offset_m: -14.76
  v0_m_s: 15.9
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 7.5
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
