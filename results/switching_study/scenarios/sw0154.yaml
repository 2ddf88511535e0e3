name: sw0154
description: m->v on time, K = 1
initial:
  ego_v0_m_s: 14.3
nvs:
- lane: 1
  offset_m: 12.67
  v0_m_s: 8.71
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.99
    q:
    - 0.0
    - 1.0
    - 0.0
