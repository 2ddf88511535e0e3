name: sw0152
description: a->m on time, K = 1
initial:
  ego_v0_m_s: 9.07
nvs:
- lane: 1
  offset_m: 12.33
  v0_m_s: 9.49
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.99
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
