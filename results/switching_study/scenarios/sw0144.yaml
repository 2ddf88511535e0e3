name: sw0144
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 13.05
nvs:
- lane: 1
  offset_m: 11.73
  v0_m_s: 12.6
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.36
    q:
    - 0.0
    - 1.0
    - 0.0
