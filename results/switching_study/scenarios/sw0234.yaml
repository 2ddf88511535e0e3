name: sw0234
description: a->s on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 9.14
nvs:
- lane: 1
  offset_m: 9.63
  v0_m_s: 10.76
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
- lane: 1
  offset_m: -20.09
  v0_m_s: 11.52
  q:
  - 1.0
  - 0.0
  - 0.0
