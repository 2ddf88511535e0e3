name: sw0006
description: a->s on time, K = 2
initial:
  ego_v0_m_s: 15.67
nvs:
- lane: 1
  offset_m: -3.76
  v0_m_s: 10.44
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.27
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -24.95
  v0_m_s: 11.02
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
