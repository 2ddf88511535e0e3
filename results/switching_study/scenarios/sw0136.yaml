name: sw0136
description: v->a on gap_below, K = 2
initial:
  ego_v0_m_s: 12.99
nvs:
- lane: 1
  offset_m: -13.97
  v0_m_s: 10.16
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 4.1
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -30.22
  v0_m_s: 10.84
  q:
  - 0.0
  - 1.0
  - 0.0
