name: sw0135
description: v->s on gap_below, K = 1
initial:
  ego_v0_m_s: 15.1
nvs:
- lane: 1
  offset_m: 12.82
  v0_m_s: 14.59
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 4.6
    q:
    - 1.0
    - 0.0
    - 0.0
