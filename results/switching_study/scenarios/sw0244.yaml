name: sw0244
description: v->a on gap_below, K = 2
initial:
  ego_v0_m_s: 13.92
nvs:
- lane: 1
  offset_m: 14.72
  v0_m_s: 9.73
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.7
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -14.19
  v0_m_s: 9.43
  q:
  - 0.0
  - 1.0
  - 0.0
