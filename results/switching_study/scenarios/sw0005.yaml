name: sw0005
description: v->m on time, K = 1
initial:
  ego_v0_m_s: 11.45
nvs:
- lane: 1
  offset_m: -3.55
  v0_m_s: 12.9
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.75
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
