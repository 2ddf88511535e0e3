name: sw0290
description: s->m on time, K = 2
initial:
  ego_v0_m_s: 15.58
nvs:
- lane: 1
  offset_m: 6.68
  v0_m_s: 10.54
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.17
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -19.65
  v0_m_s: 10.6
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
