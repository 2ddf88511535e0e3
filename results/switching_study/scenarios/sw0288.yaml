name: sw0288
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 12.89
nvs:
- lane: 1
  offset_m: 10.25
  v0_m_s: 15.19
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.66
    q:
    - 0.0
    - 1.0
    - 0.0
