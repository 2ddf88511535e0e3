name: sw0119
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 14.92
nvs:
- lane: 1
  offset_m: -13.12
  v0_m_s: 12.23
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.04
    q:
    - 0.0
    - 0.0
    - 1.0
