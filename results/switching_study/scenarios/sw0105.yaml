name: sw0105
description: m->s on gap_below, K = 1
initial:
  ego_v0_m_s: 13.57
nvs:
- lane: 1
  offset_m: 14.3
  v0_m_s: 9.12
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 6.3
    q:
    - 1.0
    - 0.0
    - 0.0
