name: sw0263
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 12.19
nvs:
- lane: 1
  offset_m: -0.18
  v0_m_s: 10.85
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 1.21
    q:
    - 0.0
    - 0.0
    - 1.0
