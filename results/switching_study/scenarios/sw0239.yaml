name: sw0239
description: m->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 14.78
nvs:
- lane: 1
  offset_m: -3.72
  v0_m_s: 13.46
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
