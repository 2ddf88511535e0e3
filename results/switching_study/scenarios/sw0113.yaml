name: sw0113
description: v->m on time, K = 1
initial:
  ego_v0_m_s: 15.54
nvs:
- lane: 1
  offset_m: -6.19
  v0_m_s: 10.11
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.75
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
