name: sw0031
description: a->v on gap_below, K = 2
initial:
  ego_v0_m_s: 15.35
nvs:
- lane: 1
  offset_m: -14.1
  v0_m_s: 15.32
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 6.6
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -41.55
  v0_m_s: 14.61
  q:
  - 0.0
  - 1.0
  - 0.0
