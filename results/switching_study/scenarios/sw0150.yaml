name: sw0150
description: a->s on time, K = 2
initial:
  ego_v0_m_s: 10.89
nvs:
- lane: 1
  offset_m: -1.47
  v0_m_s: 12.57
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.92
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -26.95
  v0_m_s: 12.07
  q:
  - 1.0
  - 0.0
  - 0.0
