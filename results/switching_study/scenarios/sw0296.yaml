name: sw0296
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 12.55
nvs:
- lane: 1
  offset_m: -11.98
  v0_m_s: 9.49
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.64
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
