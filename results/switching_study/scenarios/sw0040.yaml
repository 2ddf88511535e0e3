name: sw0040
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 12.65
nvs:
- lane: 1
  offset_m: -12.18
  v0_m_s: 9.78
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.53
    q:
    - 0.0
    - 0.0
    - 1.0
