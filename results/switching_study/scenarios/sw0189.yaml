name: sw0189
description: m->s on time, K = 1
initial:
  ego_v0_m_s: 12.21
nvs:
- lane: 1
  offset_m: -3.1
  v0_m_s: 14.47
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.29
    q:
    - 1.0
    - 0.0
    - 0.0
