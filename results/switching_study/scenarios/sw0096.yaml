name: sw0096
description: s->v on gap_below, K = 1
initial:
  ego_v0_m_s: 12.88
nvs:
- lane: 1
  offset_m: -17.2
  v0_m_s: 10.05
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.7
    q:
    - 0.0
    - 1.0
    - 0.0
