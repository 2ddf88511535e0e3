name: sw0265
description: s->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.34
nvs:
- lane: 1
  offset_m: 8.91
  v0_m_s: 9.74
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
  offset_m: -8.45
  v0_m_s: 10.11
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
