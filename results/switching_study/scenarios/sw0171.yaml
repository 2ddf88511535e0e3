name: sw0171
description: v->s on gap_below, K = 2
initial:
  ego_v0_m_s: 9.56
nvs:
- lane: 1
  offset_m: -17.8
  v0_m_s: 15.79
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 11.3
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -46.76
  v0_m_s: 14.85
  q:
  - 0.0
  - 0.0
  - 1.0
