name: sw0172
description: v->a on gap_below, K = 1
initial:
  ego_v0_m_s: 9.21
nvs:
- lane: 1
  offset_m: -13.28
  v0_m_s: 11.59
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.3
    q:
    - 0.0
    - 0.0
    - 1.0
