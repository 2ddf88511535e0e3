name: sw0165
description: m->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.59
nvs:
- lane: 1
  offset_m: -4.69
  v0_m_s: 11.84
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
