name: sw0256
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 10.36
nvs:
- lane: 1
  offset_m: -7.7
  v0_m_s: 8.97
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.26
    q:
    - 0.0
    - 0.0
    - 1.0
