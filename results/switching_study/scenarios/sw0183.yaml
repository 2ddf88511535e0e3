name: sw0183
description: v->s on time, K = 1
initial:
  ego_v0_m_s: 10.43
nvs:
- lane: 1
  offset_m: 2.5
  v0_m_s: 15.61
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.42
    q:
    - 1.0
    - 0.0
    - 0.0
