name: sw0277
description: s->a on gap_below, K = 1
initial:
  ego_v0_m_s: 12.96
nvs:
- lane: 1
  offset_m: 18.3
  v0_m_s: 11.41
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 11.8
    q:
    - 0.0
    - 0.0
    - 1.0
