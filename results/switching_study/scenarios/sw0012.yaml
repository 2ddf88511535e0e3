name: sw0012
description: s->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 15.08
nvs:
- lane: 1
  offset_m: 8.69
  v0_m_s: 11.86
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
