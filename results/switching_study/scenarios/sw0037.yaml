name: sw0037
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 11.29
nvs:
- lane: 1
  offset_m: 10.72
  v0_m_s: 12.7
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.42
    q:
    - 0.0
    - 0.0
    - 1.0
