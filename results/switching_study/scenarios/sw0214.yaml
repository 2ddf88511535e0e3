name: sw0214
description: m->v on gap_below, K = 1
initial:
  ego_v0_m_s: 8.23
nvs:
- lane: 1
  offset_m: -16.6
  v0_m_s: 8.63
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 10.1
    q:
    - 0.0
    - 1.0
    - 0.0
