name: sw0030
description: a->s on gap_below, K = 1
initial:
  ego_v0_m_s: 11.08
nvs:
- lane: 1
  offset_m: 16.8
  v0_m_s: 8.37
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 10.3
    q:
    - 1.0
    - 0.0
    - 0.0
