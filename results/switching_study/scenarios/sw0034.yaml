name: sw0034
description: m->v on gap_below, K = 2
initial:
  ego_v0_m_s: 9.67
nvs:
- lane: 1
  offset_m: 18.1
  v0_m_s: 8.42
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 11.6
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: 3.05
  v0_m_s: 9.2
  q:
  - 1.0
  - 0.0
  - 0.0
