name: sw0024
description: s->v on gap_below, K = 2
initial:
  ego_v0_m_s: 9.75
nvs:
- lane: 1
  offset_m: -17.4
  v0_m_s: 15.35
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.9
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -32.91
  v0_m_s: 14.73
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
