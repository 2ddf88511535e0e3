name: sw0075
description: v->s on time, K = 1
initial:
  ego_v0_m_s: 14.6
nvs:
- lane: 1
  offset_m: -11.48
  v0_m_s: 10.48
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.78
    q:
    - 1.0
    - 0.0
    - 0.0
