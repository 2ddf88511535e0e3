name: sw0042
description: a->s on time, K = 1
initial:
  ego_v0_m_s: 8.83
nvs:
- lane: 1
  offset_m: 11.66
  v0_m_s: 10.86
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.99
    q:
    - 1.0
    - 0.0
    - 0.0
