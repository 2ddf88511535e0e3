name: sw0017
description: v->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 12.12
nvs:
- lane: 1
  offset_m: 6.53
  v0_m_s: 11.11
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -11.76
  v0_m_s: 10.62
  q:
  - 0.0
  - 0.0
  - 1.0
