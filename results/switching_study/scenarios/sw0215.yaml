name: sw0215
description: m->a on gap_below, K = 1
initial:
  ego_v0_m_s: 8.23
nvs:
- lane: 1
  offset_m: 14.46
  v0_m_s: 9.87
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 5.2
    q:
    - 0.0
    - 0.0
    - 1.0
