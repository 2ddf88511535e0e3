name: sw0219
description: v->s on time, K = 1
initial:
  ego_v0_m_s: 8.47
nvs:
- lane: 1
  offset_m: 5.93
  v0_m_s: 14.05
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.71
    q:
    - 1.0
    - 0.0
    - 0.0
