name: sw0279
description: v->s on gap_below, K = 2
initial:
  ego_v0_m_s: 12.57
nvs:
- lane: 1
  offset_m: -17.2
  v0_m_s: 15.05
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.7
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -46.43
  v0_m_s: 15.0
  q:
  - 0.0
  - 0.0
  - 1.0
