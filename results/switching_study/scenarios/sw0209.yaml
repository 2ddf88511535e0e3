name: sw0209
description: v->m on gap_below, K = 2
initial:
  ego_v0_m_s: 10.2
nvs:
- lane: 1
  offset_m: -13.58
  v0_m_s: 8.34
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.8
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -31.52
  v0_m_s: 8.16
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
