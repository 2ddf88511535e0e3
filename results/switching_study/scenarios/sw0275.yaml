name: sw0275
description: m->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.67
nvs:
- lane: 1
  offset_m: 7.91
  v0_m_s: 10.29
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
