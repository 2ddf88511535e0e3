name: sw0052
description: v->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 14.92
nvs:
- lane: 1
  offset_m: -8.63
  v0_m_s: 13.85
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
- lane: 1
  offset_m: -27.81
  v0_m_s: 14.61
  q:
  - 0.0
  - 0.0
  - 1.0
