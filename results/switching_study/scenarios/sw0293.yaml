name: sw0293
description: v->m on time, K = 2
initial:
  ego_v0_m_s: 15.54
nvs:
- lane: 1
  offset_m: 14.61
  v0_m_s: 13.91
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.91
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -10.29
  v0_m_s: 14.33
  q:
  - 1.0
  - 0.0
  - 0.0
