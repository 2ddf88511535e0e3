name: sw0074
description: s->m on time, K = 1
initial:
  ego_v0_m_s: 15.65
nvs:
- lane: 1
  offset_m: -2.13
  v0_m_s: 13.4
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.83
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
