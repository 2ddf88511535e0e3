name: sw0021
description: m->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.08
nvs:
- lane: 1
  offset_m: -9.19
  v0_m_s: 15.9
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
