name: sw0138
description: a->s on gap_below, K = 1
initial:
  ego_v0_m_s: 14.64
nvs:
- lane: 1
  offset_m: 14.84
  v0_m_s: 8.9
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 5.3
    q:
    - 1.0
    - 0.0
    - 0.0
