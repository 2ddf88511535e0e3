name: sw0210
description: a->s on gap_below, K = 1
initial:
  ego_v0_m_s: 12.37
nvs:
- lane: 1
  offset_m: 14.69
  v0_m_s: 12.96
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 8.1
    q:
    - 1.0
    - 0.0
    - 0.0
