name: sw0137
description: v->m on gap_below, K = 1
initial:
  ego_v0_m_s: 9.62
nvs:
- lane: 1
  offset_m: 18.4
  v0_m_s: 10.34
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 11.9
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
