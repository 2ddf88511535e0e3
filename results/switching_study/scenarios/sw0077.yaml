name: sw0077
description: v->m on time, K = 1
initial:
  ego_v0_m_s: 12.3
nvs:
- lane: 1
  offset_m: 2.99
  v0_m_s: 10.66
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.36
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
