name: sw0148
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 9.83
nvs:
- lane: 1
  offset_m: 1.37
  v0_m_s: 15.3
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.5
    q:
    - 0.0
    - 0.0
    - 1.0
