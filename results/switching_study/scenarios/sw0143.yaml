name: sw0143
description: m->a on gap_below, K = 2
initial:
  ego_v0_m_s: 14.0
nvs:
- lane: 1
  offset_m: 16.3
  v0_m_s: 9.07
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
  offset_m: -6.48
  v0_m_s: 8.68
  q:
  - 0.0
  - 1.0
  - 0.0
