name: sw0204
description: s->v on gap_below, K = 1
initial:
  ego_v0_m_s: 14.7
nvs:
- lane: 1
  offset_m: -13.18
  v0_m_s: 8.79
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.4
    q:
    - 0.0
    - 1.0
    - 0.0
