name: sw0011
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 14.51
nvs:
- lane: 1
  offset_m: -5.33
  v0_m_s: 8.55
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.35
    q:
    - 0.0
    - 0.0
    - 1.0
