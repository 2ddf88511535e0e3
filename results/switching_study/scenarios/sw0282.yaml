name: sw0282
description: a->s on gap_below, K = 1
initial:
  ego_v0_m_s: 15.73
nvs:
- lane: 1
  offset_m: -18.0
  v0_m_s: 11.36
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
