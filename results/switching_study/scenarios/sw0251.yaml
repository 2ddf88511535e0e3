name: sw0251
description: m->a on gap_below, K = 2
initial:
  ego_v0_m_s: 10.64
nvs:
- lane: 1
  offset_m: 16.3
  v0_m_s: 8.65
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 9.8
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -9.97
  v0_m_s: 8.3
  q:
  - 0.0
  - 0.0
  - 1.0
