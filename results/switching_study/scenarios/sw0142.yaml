name: sw0142
description: m->v on gap_below, K = 1
initial:
  ego_v0_m_s: 15.1
nvs:
- lane: 1
  offset_m: 14.88
  v0_m_s: 8.09
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 8.0
    q:
    - 0.0
    - 1.0
    - 0.0
