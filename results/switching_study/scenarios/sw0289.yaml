name: sw0289
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 12.49
nvs:
- lane: 1
  offset_m: 7.19
  v0_m_s: 8.97
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.75
    q:
    - 0.0
    - 0.0
    - 1.0
