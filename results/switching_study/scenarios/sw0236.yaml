name: sw0236
description: a->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.89
nvs:
- lane: 1
  offset_m: -8.07
  v0_m_s: 14.8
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
