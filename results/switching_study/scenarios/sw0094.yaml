name: sw0094
description: m->v on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 14.26
nvs:
- lane: 1
  offset_m: 4.76
  v0_m_s: 14.49
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -24.95
  v0_m_s: 13.81
  q:
  - 1.0
  - 0.0
  - 0.0
