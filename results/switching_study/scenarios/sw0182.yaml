name: sw0182
description: s->m on time, K = 1
initial:
  ego_v0_m_s: 12.58
nvs:
- lane: 1
  offset_m: -11.79
  v0_m_s: 9.69
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.3
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
