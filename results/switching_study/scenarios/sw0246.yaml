name: sw0246
description: a->s on gap_below, K = 1
initial:
  ego_v0_m_s: 8.9
nvs:
- lane: 1
  offset_m: -16.5
  v0_m_s: 14.81
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 10.0
    q:
    - 1.0
    - 0.0
    - 0.0
