name: sw0195
description: v->s on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 10.38
nvs:
- lane: 1
  offset_m: 8.47
  v0_m_s: 15.74
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -18.36
  v0_m_s: 15.9
  q:
  - 0.0
  - 1.0
  - 0.0
