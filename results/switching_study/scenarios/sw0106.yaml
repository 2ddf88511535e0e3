name: sw0106
description: m->v on gap_below, K = 1
initial:
  ego_v0_m_s: 8.23
nvs:
- lane: 1
  offset_m: 14.85
  v0_m_s: 8.18
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 7.3
    q:
    - 0.0
    - 1.0
    - 0.0
