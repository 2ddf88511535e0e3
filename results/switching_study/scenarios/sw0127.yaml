name: sw0127
description: a->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 14.95
nvs:
- lane: 1
  offset_m: 7.58
  v0_m_s: 14.55
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
