name: sw0025
description: s->a on gap_below, K = 1
initial:
  ego_v0_m_s: 8.79
nvs:
- lane: 1
  offset_m: 15.3
  v0_m_s: 10.56
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 8.8
    q:
    - 0.0
    - 0.0
    - 1.0
