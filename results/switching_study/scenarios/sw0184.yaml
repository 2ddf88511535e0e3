name: sw0184
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 13.01
nvs:
- lane: 1
  offset_m: -13.2
  v0_m_s: 14.28
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.54
    q:
    - 0.0
    - 0.0
    - 1.0
