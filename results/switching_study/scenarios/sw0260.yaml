name: sw0260
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 14.28
nvs:
- lane: 1
  offset_m: 11.79
  v0_m_s: 15.48
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 3.31
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
