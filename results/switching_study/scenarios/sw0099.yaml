name: sw0099
description: v->s on gap_below, K = 1
initial:
  ego_v0_m_s: 11.34
nvs:
- lane: 1
  offset_m: 17.8
  v0_m_s: 13.42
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
