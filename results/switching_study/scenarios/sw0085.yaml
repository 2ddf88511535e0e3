name: sw0085
description: s->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 15.03
nvs:
- lane: 1
  offset_m: -1.76
  v0_m_s: 11.88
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
