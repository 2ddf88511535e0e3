name: sw0176
description: a->m on gap_below, K = 1
initial:
  ego_v0_m_s: 10.77
nvs:
- lane: 1
  offset_m: 17.6
  v0_m_s: 8.78
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 11.1
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
