name: sw0261
description: m->s on time, K = 1
initial:
  ego_v0_m_s: 15.97
nvs:
- lane: 1
  offset_m: -4.89
  v0_m_s: 10.08
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 1.3
    q:
    - 1.0
    - 0.0
    - 0.0
