name: sw0020
description: a->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.17
nvs:
- lane: 1
  offset_m: -14.63
  v0_m_s: 11.92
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
  offset_m: -43.66
  v0_m_s: 11.87
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
