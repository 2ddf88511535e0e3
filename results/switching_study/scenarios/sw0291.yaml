name: sw0291
description: v->s on time, K = 1
initial:
  ego_v0_m_s: 13.94
nvs:
- lane: 1
  offset_m: 12.84
  v0_m_s: 12.95
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.4
    q:
    - 1.0
    - 0.0
    - 0.0
