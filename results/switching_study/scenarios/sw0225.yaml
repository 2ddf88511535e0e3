name: sw0225
description: m->s on time, K = 1
initial:
  ego_v0_m_s: 10.48
nvs:
- lane: 1
  offset_m: -10.19
  v0_m_s: 13.3
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.62
    q:
    - 1.0
    - 0.0
    - 0.0
