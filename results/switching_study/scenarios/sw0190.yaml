name: sw0190
description: m->v on time, K = 1
initial:
  ego_v0_m_s: 14.39
nvs:
- lane: 1
  offset_m: 8.57
  v0_m_s: 11.44
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.3
    q:
    - 0.0
    - 1.0
    - 0.0
