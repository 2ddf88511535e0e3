name: sw0027
description: v->s on gap_below, K = 2
initial:
  ego_v0_m_s: 11.36
nvs:
- lane: 1
  offset_m: 17.7
  v0_m_s: 13.74
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 11.2
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -8.23
  v0_m_s: 13.25
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
