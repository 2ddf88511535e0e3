name: sw0159
description: v->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.08
nvs:
- lane: 1
  offset_m: 13.34
  v0_m_s: 8.21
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
