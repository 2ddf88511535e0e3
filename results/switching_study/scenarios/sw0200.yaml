name: sw0200
description: a->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 13.76
nvs:
- lane: 1
  offset_m: -3.84
  v0_m_s: 15.57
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
