name: sw0217
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 11.56
nvs:
- lane: 1
  offset_m: 11.09
  v0_m_s: 8.11
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.95
    q:
    - 0.0
    - 0.0
    - 1.0
