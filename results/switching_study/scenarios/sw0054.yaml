name: sw0054
description: a->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 12.76
nvs:
- lane: 1
  offset_m: 7.98
  v0_m_s: 15.47
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
