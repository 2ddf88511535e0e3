name: sw0297
description: m->s on time, K = 2
initial:
  ego_v0_m_s: 11.16
nvs:
- lane: 1
  offset_m: 2.45
  v0_m_s: 9.58
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.19
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -22.19
  v0_m_s: 9.68
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
