name: sw0220
description: v->a on time, K = 2
initial:
  ego_v0_m_s: 11.81
nvs:
- lane: 1
  offset_m: -10.58
  v0_m_s: 13.94
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.08
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -38.62
  v0_m_s: 14.42
  q:
  - 0.0
  - 1.0
  - 0.0
