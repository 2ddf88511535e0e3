name: sw0047
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 12.98
nvs:
- lane: 1
  offset_m: 14.67
  v0_m_s: 12.34
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 1.79
    q:
    - 0.0
    - 0.0
    - 1.0
