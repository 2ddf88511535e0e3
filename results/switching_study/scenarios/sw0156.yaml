name: sw0156
description: s->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.42
nvs:
- lane: 1
  offset_m: 5.55
  v0_m_s: 13.57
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
