name: sw0004
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 13.74
nvs:
- lane: 1
  offset_m: -5.24
  v0_m_s: 13.78
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.57
    q:
    - 0.0
    - 0.0
    - 1.0
