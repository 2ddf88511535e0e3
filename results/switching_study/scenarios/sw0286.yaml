name: sw0286
description: m->v on gap_below, K = 2
initial:
  ego_v0_m_s: 8.57
nvs:
- lane: 1
  offset_m: -13.43
  v0_m_s: 15.3
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 5.7
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -32.49
  v0_m_s: 15.2
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
