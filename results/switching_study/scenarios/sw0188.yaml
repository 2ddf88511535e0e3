name: sw0188
description: a->m on time, K = 2
initial:
  ego_v0_m_s: 14.49
nvs:
- lane: 1
  offset_m: -9.32
  v0_m_s: 9.58
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.87
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -27.72
  v0_m_s: 9.83
  q:
  - 0.0
  - 1.0
  - 0.0
