name: sw0151
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 14.39
nvs:
- lane: 1
  offset_m: 6.79
  v0_m_s: 12.14
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.6
    q:
    - 0.0
    - 1.0
    - 0.0
