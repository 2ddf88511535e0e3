name: sw0076
description: v->a on time, K = 2
initial:
  ego_v0_m_s: 10.28
nvs:
- lane: 1
  offset_m: 4.97
  v0_m_s: 10.12
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.28
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -13.79
  v0_m_s: 9.22
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
