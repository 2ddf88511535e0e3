name: sw0145
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 8.35
nvs:
- lane: 1
  offset_m: 1.54
  v0_m_s: 8.76
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.14
    q:
    - 0.0
    - 0.0
    - 1.0
