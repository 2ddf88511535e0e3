name: sw0056
description: a->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 14.4
nvs:
- lane: 1
  offset_m: -5.47
  v0_m_s: 14.9
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
