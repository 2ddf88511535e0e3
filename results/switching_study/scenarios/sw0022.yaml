name: sw0022
description: m->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.85
nvs:
- lane: 1
  offset_m: 6.3
  v0_m_s: 12.08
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
