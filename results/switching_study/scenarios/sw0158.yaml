name: sw0158
description: s->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.72
nvs:
- lane: 1
  offset_m: 8.32
  v0_m_s: 13.47
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
