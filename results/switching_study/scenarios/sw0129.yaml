name: sw0129
description: m->s on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.2
nvs:
- lane: 1
  offset_m: 13.45
  v0_m_s: 11.79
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
  offset_m: -12.77
  v0_m_s: 11.93
  q:
  - 0.0
  - 0.0
  - 1.0
