name: sw0205
description: s->a on gap_below, K = 1
initial:
  ego_v0_m_s: 9.4
nvs:
- lane: 1
  offset_m: -16.8
  v0_m_s: 14.78
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.3
    q:
    - 0.0
    - 0.0
    - 1.0
