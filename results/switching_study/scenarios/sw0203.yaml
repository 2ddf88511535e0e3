name: sw0203
description: m->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.71
nvs:
- lane: 1
  offset_m: 9.31
  v0_m_s: 9.24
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
