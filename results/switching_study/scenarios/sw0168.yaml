name: sw0168
description: s->v on gap_below, K = 1
initial:
  ego_v0_m_s: 10.42
nvs:
- lane: 1
  offset_m: -17.5
  v0_m_s: 14.66
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 11.0
    q:
    - 0.0
    - 1.0
    - 0.0
