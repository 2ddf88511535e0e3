name: sw0211
description: a->v on gap_below, K = 1
initial:
  ego_v0_m_s: 8.45
nvs:
- lane: 1
  offset_m: -12.47
  v0_m_s: 13.45
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 5.0
    q:
    - 0.0
    - 1.0
    - 0.0
