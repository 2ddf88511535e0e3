name: sw0026
description: s->m on gap_below, K = 1
initial:
  ego_v0_m_s: 14.34
nvs:
- lane: 1
  offset_m: -13.97
  v0_m_s: 10.14
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.3
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
