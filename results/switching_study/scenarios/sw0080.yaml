name: sw0080
description: a->m on time, K = 2
initial:
  ego_v0_m_s: 15.99
nvs:
- lane: 1
  offset_m: -1.27
  v0_m_s: 8.82
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.44
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -26.3
  v0_m_s: 8.63
  q:
  - 1.0
  - 0.0
  - 0.0
