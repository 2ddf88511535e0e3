name: sw0050
description: s->m on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 11.49
nvs:
- lane: 1
  offset_m: 6.8
  v0_m_s: 14.86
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
