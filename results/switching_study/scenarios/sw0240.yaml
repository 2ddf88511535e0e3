name: sw0240
description: s->v on gap_below, K = 1
initial:
  ego_v0_m_s: 8.93
nvs:
- lane: 1
  offset_m: 13.57
  v0_m_s: 15.93
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.3
    q:
    - 0.0
    - 1.0
    - 0.0
