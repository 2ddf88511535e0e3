name: sw0115
description: a->v on time, K = 2
initial:
  ego_v0_m_s: 11.16
nvs:
- lane: 1
  offset_m: -7.08
  v0_m_s: 9.35
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.51
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -35.89
  v0_m_s: 8.42
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
