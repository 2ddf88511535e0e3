name: sw0098
description: s->m on gap_below, K = 1
initial:
  ego_v0_m_s: 8.47
nvs:
- lane: 1
  offset_m: -14.19
  v0_m_s: 15.36
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.7
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
