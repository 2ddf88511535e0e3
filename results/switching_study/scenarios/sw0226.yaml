name: sw0226
description: m->v on time, K = 1
initial:
  ego_v0_m_s: 8.2
nvs:
- lane: 1
  offset_m: 8.35
  v0_m_s: 11.2
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 1.05
    q:
    - 0.0
    - 1.0
    - 0.0
