name: sw0018
description: a->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.59
nvs:
- lane: 1
  offset_m: 6.17
  v0_m_s: 12.32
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
