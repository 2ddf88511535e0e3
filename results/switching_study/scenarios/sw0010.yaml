name: sw0010
description: m->v on time, K = 2
initial:
  ego_v0_m_s: 13.18
nvs:
- lane: 1
  offset_m: -7.18
  v0_m_s: 10.95
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.02
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -25.33
  v0_m_s: 11.91
  q:
  - 1.0
  - 0.0
  - 0.0
