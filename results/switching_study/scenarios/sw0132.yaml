name: sw0132
description: s->v on gap_below, K = 2
initial:
  ego_v0_m_s: 9.25
nvs:
- lane: 1
  offset_m: 14.34
  v0_m_s: 10.76
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 7.6
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -1.74
  v0_m_s: 11.16
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
