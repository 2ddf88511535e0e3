name: sw0253
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 13.53
nvs:
- lane: 1
  offset_m: 2.68
  v0_m_s: 9.12
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.01
    q:
    - 0.0
    - 0.0
    - 1.0
