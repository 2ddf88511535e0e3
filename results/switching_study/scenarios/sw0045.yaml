name: sw0045
description: m->s on time, K = 2
initial:
  ego_v0_m_s: 12.85
nvs:
- lane: 1
  offset_m: -3.13
  v0_m_s: 10.99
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
- lane: 1
  offset_m: -29.17
  v0_m_s: 10.72
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
