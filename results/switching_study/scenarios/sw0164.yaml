name: sw0164
description: a->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 9.43
nvs:
- lane: 1
  offset_m: 12.21
  v0_m_s: 9.89
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -7.32
  v0_m_s: 10.88
  q:
  - 0.0
  - 1.0
  - 0.0
