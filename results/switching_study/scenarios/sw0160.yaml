name: sw0160
description: v->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 12.11
nvs:
- lane: 1
  offset_m: 13.6
  v0_m_s: 11.36
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -13.63
  v0_m_s: 10.42
  q:
  - 0.0
  - 0.0
  - 1.0
