name: sw0093
description: m->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 15.07
nvs:
- lane: 1
  offset_m: 5.22
  v0_m_s: 8.71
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
