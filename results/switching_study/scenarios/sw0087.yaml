name: sw0087
description: v->s on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 8.13
nvs:
- lane: 1
  offset_m: 13.1
  v0_m_s: 8.29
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
- lane: 1
  offset_m: -16.68
  v0_m_s: 8.0
  q:
  - 0.0
  - 1.0
  - 0.0
