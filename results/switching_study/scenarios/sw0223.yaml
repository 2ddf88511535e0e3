name: sw0223
description: a->v on time, K = 2
initial:
  ego_v0_m_s: 12.48
nvs:
- lane: 1
  offset_m: 2.16
  v0_m_s: 8.93
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.69
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -24.58
  v0_m_s: 8.24
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
