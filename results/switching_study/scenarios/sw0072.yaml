name: sw0072
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 11.2
nvs:
- lane: 1
  offset_m: -10.84
  v0_m_s: 10.18
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.21
    q:
    - 0.0
    - 1.0
    - 0.0
