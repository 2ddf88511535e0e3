name: sw0066
description: a->s on gap_below, K = 2
initial:
  ego_v0_m_s: 11.95
nvs:
- lane: 1
  offset_m: 16.0
  v0_m_s: 10.16
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 9.5
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -13.24
  v0_m_s: 9.78
  q:
  - 1.0
  - 0.0
  - 0.0
