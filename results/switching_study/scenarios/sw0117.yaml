name: sw0117
description: m->s on time, K = 1
initial:
  ego_v0_m_s: 8.86
nvs:
- lane: 1
  offset_m: -6.42
  v0_m_s: 13.42
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.67
    q:
    - 1.0
    - 0.0
    - 0.0
