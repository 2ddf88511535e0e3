name: sw0089
description: v->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 14.23
nvs:
- lane: 1
  offset_m: -9.02
  v0_m_s: 12.44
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
