name: sw0221
description: v->m on time, K = 1
initial:
  ego_v0_m_s: 14.47
nvs:
- lane: 1
  offset_m: 10.39
  v0_m_s: 15.2
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.83
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
