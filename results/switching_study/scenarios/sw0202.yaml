name: sw0202
description: m->v on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 12.35
nvs:
- lane: 1
  offset_m: -8.91
  v0_m_s: 14.75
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
  offset_m: -30.35
  v0_m_s: 14.96
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
