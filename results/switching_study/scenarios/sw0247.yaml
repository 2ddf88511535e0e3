name: sw0247
description: a->v on gap_below, K = 1
initial:
  ego_v0_m_s: 13.48
nvs:
- lane: 1
  offset_m: -16.7
  v0_m_s: 10.13
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 10.2
    q:
    - 0.0
    - 1.0
    - 0.0
