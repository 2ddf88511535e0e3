name: sw0057
description: m->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 12.14
nvs:
- lane: 1
  offset_m: 6.35
  v0_m_s: 10.14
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
