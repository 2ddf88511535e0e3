name: sw0118
description: m->v on time, K = 2
initial:
  ego_v0_m_s: 14.47
nvs:
- lane: 1
  offset_m: -6.05
  v0_m_s: 14.68
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.91
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -28.75
  v0_m_s: 14.5
  q:
  - 1.0
  - 0.0
  - 0.0
