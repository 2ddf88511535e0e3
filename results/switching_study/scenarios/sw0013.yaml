name: sw0013
description: s->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 9.46
nvs:
- lane: 1
  offset_m: 4.44
  v0_m_s: 14.93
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
- lane: 1
  offset_m: -10.6
  v0_m_s: 15.11
  q:
  - 1.0
  - 0.0
  - 0.0
