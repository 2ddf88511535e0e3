name: sw0186
description: a->s on time, K = 1
initial:
  ego_v0_m_s: 12.34
nvs:
- lane: 1
  offset_m: 1.14
  v0_m_s: 10.32
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.01
    q:
    - 1.0
    - 0.0
    - 0.0
