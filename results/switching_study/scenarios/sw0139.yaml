name: sw0139
description: a->v on gap_below, K = 2
initial:
  ego_v0_m_s: 15.62
nvs:
- lane: 1
  offset_m: -17.1
  v0_m_s: 14.84
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 10.6
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -38.66
  v0_m_s: 13.89
  q:
  - 1.0
  - 0.0
  - 0.0
