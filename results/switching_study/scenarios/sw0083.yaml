name: sw0083
description: m->a on time, K = 2
initial:
  ego_v0_m_s: 11.95
nvs:
- lane: 1
  offset_m: -9.18
  v0_m_s: 8.17
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.72
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -35.53
  v0_m_s: 8.0
  q:
  - 0.0
  - 0.0
  - 1.0
