name: sw0272
description: a->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.34
nvs:
- lane: 1
  offset_m: -14.88
  v0_m_s: 13.81
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -31.15
  v0_m_s: 14.64
  q:
  - 0.0
  - 1.0
  - 0.0
