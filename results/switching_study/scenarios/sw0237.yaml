name: sw0237
description: m->s on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 14.62
nvs:
- lane: 1
  offset_m: -3.61
  v0_m_s: 11.82
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -24.28
  v0_m_s: 11.6
  q:
  - 1.0
  - 0.0
  - 0.0
