name: sw0280
description: v->a on gap_below, K = 1
initial:
  ego_v0_m_s: 15.16
nvs:
- lane: 1
  offset_m: 13.43
  v0_m_s: 15.46
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.0
    q:
    - 0.0
    - 0.0
    - 1.0
