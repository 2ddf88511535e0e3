name: sw0163
description: a->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 8.26
nvs:
- lane: 1
  offset_m: 13.35
  v0_m_s: 9.75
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
