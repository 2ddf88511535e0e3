name: sw0092
description: a->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 12.54
nvs:
- lane: 1
  offset_m: 8.65
  v0_m_s: 9.47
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
