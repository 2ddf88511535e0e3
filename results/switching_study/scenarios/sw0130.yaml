name: sw0130
description: m->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 8.34
nvs:
- lane: 1
  offset_m: -12.51
  v0_m_s: 15.6
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
