name: sw0231
description: v->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 9.26
nvs:
- lane: 1
  offset_m: 12.86
  v0_m_s: 12.68
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
