name: sw0015
description: v->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 8.26
nvs:
- lane: 1
  offset_m: 14.04
  v0_m_s: 14.83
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
