name: sw0264
description: s->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 15.3
nvs:
- lane: 1
  offset_m: -1.52
  v0_m_s: 10.54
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
