name: sw0185
description: v->m on time, K = 2
initial:
  ego_v0_m_s: 12.01
nvs:
- lane: 1
  offset_m: 1.9
  v0_m_s: 15.37
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.02
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -27.73
  v0_m_s: 15.14
  q:
  - 0.0
  - 1.0
  - 0.0
