name: sw0124
description: v->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 14.56
nvs:
- lane: 1
  offset_m: 14.1
  v0_m_s: 12.3
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
