name: sw0078
description: a->s on time, K = 1
initial:
  ego_v0_m_s: 8.17
nvs:
- lane: 1
  offset_m: 14.4
  v0_m_s: 11.17
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.59
    q:
    - 1.0
    - 0.0
    - 0.0
