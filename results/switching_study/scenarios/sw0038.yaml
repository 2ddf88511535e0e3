name: sw0038
description: s->m on time, K = 2
initial:
  ego_v0_m_s: 14.53
nvs:
- lane: 1
  offset_m: 9.04
  v0_m_s: 15.84
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.52
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -20.55
  v0_m_s: 15.07
  q:
  - 0.0
  - 0.0
  - 1.0
