name: sw0049
description: s->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 13.91
nvs:
- lane: 1
  offset_m: 8.4
  v0_m_s: 10.82
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
