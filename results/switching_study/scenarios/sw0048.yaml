name: sw0048
description: s->v on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 13.24
nvs:
- lane: 1
  offset_m: 5.6
  v0_m_s: 13.84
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
  offset_m: -10.37
  v0_m_s: 14.68
  q:
  - 0.0
  - 0.0
  - 1.0
