name: sw0252
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 11.33
nvs:
- lane: 1
  offset_m: -1.64
  v0_m_s: 14.56
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.84
    q:
    - 0.0
    - 1.0
    - 0.0
