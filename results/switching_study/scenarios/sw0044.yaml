name: sw0044
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 8.25
nvs:
- lane: 1
  offset_m: 14.72
  v0_m_s: 15.08
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 3.87
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
