name: sw0114
description: a->s on time, K = 1
initial:
  ego_v0_m_s: 14.78
nvs:
- lane: 1
  offset_m: 0.31
  v0_m_s: 8.41
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.86
    q:
    - 1.0
    - 0.0
    - 0.0
