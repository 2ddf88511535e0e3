name: sw0207
description: v->s on gap_below, K = 1
initial:
  ego_v0_m_s: 11.29
nvs:
- lane: 1
  offset_m: 18.0
  v0_m_s: 8.52
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 11.5
    q:
    - 1.0
    - 0.0
    - 0.0
