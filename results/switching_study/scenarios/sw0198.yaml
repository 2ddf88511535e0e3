name: sw0198
description: a->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 8.47
nvs:
- lane: 1
  offset_m: -4.83
  v0_m_s: 8.43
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
