name: sw0079
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 9.47
nvs:
- lane: 1
  offset_m: -13.53
  v0_m_s: 10.93
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.4
    q:
    - 0.0
    - 1.0
    - 0.0
