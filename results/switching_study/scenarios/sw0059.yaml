name: sw0059
description: m->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 13.18
nvs:
- lane: 1
  offset_m: 1.39
  v0_m_s: 10.2
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -23.11
  v0_m_s: 10.51
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
