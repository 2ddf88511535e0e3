name: sw0073
description: s->a on time, K = 2
initial:
  ego_v0_m_s: 9.06
nvs:
- lane: 1
  offset_m: -7.57
  v0_m_s: 15.01
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.9
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -34.82
  v0_m_s: 15.34
  q:
  - 0.0
  - 1.0
  - 0.0
