name: sw0222
description: a->s on time, K = 1
initial:
  ego_v0_m_s: 8.47
nvs:
- lane: 1
  offset_m: 14.95
  v0_m_s: 15.16
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 3.92
    q:
    - 1.0
    - 0.0
    - 0.0
