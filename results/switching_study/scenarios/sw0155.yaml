name: sw0155
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 9.86
nvs:
- lane: 1
  offset_m: 6.06
  v0_m_s: 15.81
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.56
    q:
    - 0.0
    - 0.0
    - 1.0
