name: sw0269
description: v->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 14.26
nvs:
- lane: 1
  offset_m: 2.86
  v0_m_s: 13.15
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
  offset_m: -13.55
  v0_m_s: 13.6
  q:
  - 0.0
  - 0.0
  - 1.0
