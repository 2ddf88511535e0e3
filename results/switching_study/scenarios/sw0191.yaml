name: sw0191
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 11.52
nvs:
- lane: 1
  offset_m: 13.67
  v0_m_s: 11.82
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.64
    q:
    - 0.0
    - 0.0
    - 1.0
