name: sw0149
description: v->m on time, K = 1
initial:
  ego_v0_m_s: 10.81
nvs:
- lane: 1
  offset_m: 0.47
  v0_m_s: 13.4
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.41
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
