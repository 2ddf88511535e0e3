name: sw0126
description: a->s on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 9.11
nvs:
- lane: 1
  offset_m: 0.23
  v0_m_s: 15.84
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
