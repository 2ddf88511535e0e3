name: sw0116
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 10.3
nvs:
- lane: 1
  offset_m: -13.97
  v0_m_s: 12.61
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.37
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
