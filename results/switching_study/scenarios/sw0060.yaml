name: sw0060
description: s->v on gap_below, K = 1
initial:
  ego_v0_m_s: 12.03
nvs:
- lane: 1
  offset_m: -14.99
  v0_m_s: 14.57
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.1
    q:
    - 0.0
    - 1.0
    - 0.0
