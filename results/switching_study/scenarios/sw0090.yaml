name: sw0090
description: a->s on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 8.57
nvs:
- lane: 1
  offset_m: -14.98
  v0_m_s: 9.55
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -34.88
  v0_m_s: 9.17
  q:
  - 0.0
  - 1.0
  - 0.0
