name: sw0199
description: a->v on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.42
nvs:
- lane: 1
  offset_m: -10.62
  v0_m_s: 10.3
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
- lane: 1
  offset_m: -27.35
  v0_m_s: 9.61
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
