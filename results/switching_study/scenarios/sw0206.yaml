name: sw0206
description: s->m on gap_below, K = 2
initial:
  ego_v0_m_s: 15.73
nvs:
- lane: 1
  offset_m: 14.12
  v0_m_s: 14.01
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 4.9
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -5.85
  v0_m_s: 14.24
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
