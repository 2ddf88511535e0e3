name: sw0227
description: m->a on time, K = 2
initial:
  ego_v0_m_s: 12.64
nvs:
- lane: 1
  offset_m: -11.51
  v0_m_s: 11.79
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.18
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -30.37
  v0_m_s: 12.78
  q:
  - 0.0
  - 0.0
  - 1.0
