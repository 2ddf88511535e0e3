name: sw0070
description: m->v on gap_below, K = 1
initial:
  ego_v0_m_s: 15.58
nvs:
- lane: 1
  offset_m: -17.3
  v0_m_s: 10.51
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 10.8
    q:
    - 0.0
    - 1.0
    - 0.0
