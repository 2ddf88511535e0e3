name: sw0064
description: v->a on gap_below, K = 1
initial:
  ego_v0_m_s: 9.41
nvs:
- lane: 1
  offset_m: -14.64
  v0_m_s: 11.6
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.4
    q:
    - 0.0
    - 0.0
    - 1.0
