name: sw0229
description: s->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.78
nvs:
- lane: 1
  offset_m: 11.83
  v0_m_s: 8.92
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
