name: sw0257
description: v->m on time, K = 1
initial:
  ego_v0_m_s: 10.71
nvs:
- lane: 1
  offset_m: -12.28
  v0_m_s: 11.05
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.13
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
