name: sw0192
description: s->v on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 14.14
nvs:
- lane: 1
  offset_m: -12.92
  v0_m_s: 13.88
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
- lane: 1
  offset_m: -31.03
  v0_m_s: 13.2
  q:
  - 0.0
  - 0.0
  - 1.0
