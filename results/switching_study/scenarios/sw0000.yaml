name: sw0000
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 13.62
nvs:
- lane: 1
  offset_m: 10.27
  v0_m_s: 12.94
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.62
    q:
    - 0.0
    - 1.0
    - 0.0
