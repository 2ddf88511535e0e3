name: sw0102
description: a->s on gap_below, K = 1
initial:
  ego_v0_m_s: 14.42
nvs:
- lane: 1
  offset_m: 14.06
  v0_m_s: 10.5
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 7.5
    q:
    - 1.0
    - 0.0
    - 0.0
