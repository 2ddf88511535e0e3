name: sw0224
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 8.11
nvs:
- lane: 1
  offset_m: -7.23
  v0_m_s: 10.63
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.36
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
