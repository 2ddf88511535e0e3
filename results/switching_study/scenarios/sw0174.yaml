name: sw0174
description: a->s on gap_below, K = 2
initial:
  ego_v0_m_s: 10.59
nvs:
- lane: 1
  offset_m: 18.0
  v0_m_s: 15.75
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 11.5
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: 0.91
  v0_m_s: 15.04
  q:
  - 1.0
  - 0.0
  - 0.0
