name: sw0250
description: m->v on gap_below, K = 1
initial:
  ego_v0_m_s: 11.66
nvs:
- lane: 1
  offset_m: -15.0
  v0_m_s: 8.77
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 8.5
    q:
    - 0.0
    - 1.0
    - 0.0
