name: sw0167
description: m->a on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.41
nvs:
- lane: 1
  offset_m: 13.29
  v0_m_s: 11.86
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -1.82
  v0_m_s: 11.3
  q:
  - 0.0
  - 1.0
  - 0.0
