name: sw0230
description: s->m on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 9.83
nvs:
- lane: 1
  offset_m: 14.48
  v0_m_s: 11.97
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
  offset_m: -2.35
  v0_m_s: 11.44
  q:
  - 0.0
  - 0.0
  - 1.0
