name: sw0120
description: s->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 8.94
nvs:
- lane: 1
  offset_m: 1.3
  v0_m_s: 9.47
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
