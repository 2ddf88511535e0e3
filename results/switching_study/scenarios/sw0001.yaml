name: sw0001
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 11.89
nvs:
- lane: 1
  offset_m: -9.67
  v0_m_s: 12.82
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
