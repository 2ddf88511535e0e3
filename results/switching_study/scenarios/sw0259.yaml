name: sw0259
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 13.66
nvs:
- lane: 1
  offset_m: 11.61
  v0_m_s: 15.88
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 3.91
    q:
    - 0.0
    - 1.0
    - 0.0
