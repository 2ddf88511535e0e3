name: sw0121
description: s->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 15.03
nvs:
- lane: 1
  offset_m: 12.24
  v0_m_s: 14.61
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
