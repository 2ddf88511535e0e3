name: sw0258
description: a->s on time, K = 2
initial:
  ego_v0_m_s: 9.82
nvs:
- lane: 1
  offset_m: -10.47
  v0_m_s: 10.72
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.98
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -32.16
  v0_m_s: 10.37
  q:
  - 1.0
  - 0.0
  - 0.0
