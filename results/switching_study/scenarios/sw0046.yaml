name: sw0046
description: m->v on time, K = 1
initial:
  ego_v0_m_s: 14.64
nvs:
- lane: 1
  offset_m: -12.31
  v0_m_s: 14.15
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.77
    q:
    - 0.0
    - 1.0
    - 0.0
