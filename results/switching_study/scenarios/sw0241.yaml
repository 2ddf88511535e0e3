name: sw0241
description: s->a on gap_below, K = 2
initial:
  ego_v0_m_s: 10.11
nvs:
- lane: 1
  offset_m: 15.8
  v0_m_s: 12.53
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.3
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -13.07
  v0_m_s: 12.14
  q:
  - 0.0
  - 1.0
  - 0.0
