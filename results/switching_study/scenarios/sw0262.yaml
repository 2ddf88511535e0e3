name: sw0262
description: m->v on time, K = 2
initial:
  ego_v0_m_s: 12.21
nvs:
- lane: 1
  offset_m: 11.97
  v0_m_s: 15.52
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 1.48
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -13.87
  v0_m_s: 16.0
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
