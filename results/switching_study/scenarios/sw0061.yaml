name: sw0061
description: s->a on gap_below, K = 1
initial:
  ego_v0_m_s: 12.83
nvs:
- lane: 1
  offset_m: -12.56
  v0_m_s: 9.83
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.2
    q:
    - 0.0
    - 0.0
    - 1.0
