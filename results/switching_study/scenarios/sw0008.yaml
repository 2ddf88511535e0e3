name: sw0008
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 9.79
nvs:
- lane: 1
  offset_m: 10.24
  v0_m_s: 10.43
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.88
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
