name: sw0157
description: s->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 13.24
nvs:
- lane: 1
  offset_m: -4.49
  v0_m_s: 15.89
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
  offset_m: -26.43
  v0_m_s: 15.09
  q:
  - 1.0
  - 0.0
  - 0.0
