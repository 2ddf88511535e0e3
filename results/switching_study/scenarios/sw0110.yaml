name: sw0110
description: s->m on time, K = 1
initial:
  ego_v0_m_s: 9.22
nvs:
- lane: 1
  offset_m: 12.26
  v0_m_s: 11.2
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.34
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
