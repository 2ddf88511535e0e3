name: sw0009
description: m->s on time, K = 1
initial:
  ego_v0_m_s: 8.53
nvs:
- lane: 1
  offset_m: 11.65
  v0_m_s: 15.61
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 1.54
    q:
    - 1.0
    - 0.0
    - 0.0
