name: sw0103
description: a->v on gap_below, K = 1
initial:
  ego_v0_m_s: 11.1
nvs:
- lane: 1
  offset_m: -16.6
  v0_m_s: 11.36
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 10.1
    q:
    - 0.0
    - 1.0
    - 0.0
