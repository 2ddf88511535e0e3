name: sw0122
description: s->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 14.98
nvs:
- lane: 1
  offset_m: -1.57
  v0_m_s: 13.41
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -24.2
  v0_m_s: 13.83
  q:
  - 1.0
  - 0.0
  - 0.0
