name: sw0112
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 12.29
nvs:
- lane: 1
  offset_m: -2.15
  v0_m_s: 10.07
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.88
    q:
    - 0.0
    - 0.0
    - 1.0
