name: sw0108
description: s->v on time, K = 2
initial:
  ego_v0_m_s: 15.37
nvs:
- lane: 1
  offset_m: 8.9
  v0_m_s: 13.51
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.7
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -12.03
  v0_m_s: 13.27
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
