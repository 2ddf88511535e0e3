name: sw0255
description: v->s on time, K = 2
initial:
  ego_v0_m_s: 8.35
nvs:
- lane: 1
  offset_m: -13.53
  v0_m_s: 12.81
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.19
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -32.76
  v0_m_s: 12.5
  q:
  - 0.0
  - 1.0
  - 0.0
