name: sw0019
description: a->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.56
nvs:
- lane: 1
  offset_m: -14.86
  v0_m_s: 8.43
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
