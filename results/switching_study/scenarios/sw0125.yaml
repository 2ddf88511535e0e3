name: sw0125
description: v->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 11.97
nvs:
- lane: 1
  offset_m: 4.08
  v0_m_s: 12.04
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
  offset_m: -20.52
  v0_m_s: 12.47
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
