name: sw0267
description: v->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 15.2
nvs:
- lane: 1
  offset_m: 3.74
  v0_m_s: 14.77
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
