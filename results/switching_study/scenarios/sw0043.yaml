name: sw0043
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 13.75
nvs:
- lane: 1
  offset_m: -8.59
  v0_m_s: 15.18
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.3
    q:
    - 0.0
    - 1.0
    - 0.0
