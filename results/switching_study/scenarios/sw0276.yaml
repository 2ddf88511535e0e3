name: sw0276
description: s->v on gap_below, K = 2
initial:
  ego_v0_m_s: 11.94
nvs:
- lane: 1
  offset_m: 16.1
  v0_m_s: 10.14
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.6
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -2.64
  v0_m_s: 10.8
  q:
  - 0.0
  - 0.0
  - 1.0
