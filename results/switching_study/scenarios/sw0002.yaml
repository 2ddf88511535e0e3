name: sw0002
description: s->m on time, K = 1
initial:
  ego_v0_m_s: 8.49
nvs:
- lane: 1
  offset_m: 6.96
  v0_m_s: 9.26
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.66
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
