name: sw0295
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 15.31
nvs:
- lane: 1
  offset_m: 2.83
  v0_m_s: 10.84
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.8
    q:
    - 0.0
    - 1.0
    - 0.0
