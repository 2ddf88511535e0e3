name: sw0111
description: v->s on time, K = 2
initial:
  ego_v0_m_s: 14.51
nvs:
- lane: 1
  offset_m: -8.86
  v0_m_s: 12.43
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.6
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -30.21
  v0_m_s: 12.62
  q:
  - 0.0
  - 1.0
  - 0.0
