name: sw0051
description: v->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 9.79
nvs:
- lane: 1
  offset_m: 0.28
  v0_m_s: 11.13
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
