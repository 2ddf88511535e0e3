name: sw0062
description: s->m on gap_below, K = 2
initial:
  ego_v0_m_s: 9.64
nvs:
- lane: 1
  offset_m: 16.2
  v0_m_s: 14.7
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.7
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -4.23
  v0_m_s: 13.92
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
