name: sw0153
description: m->s on time, K = 2
initial:
  ego_v0_m_s: 13.95
nvs:
- lane: 1
  offset_m: 1.03
  v0_m_s: 13.31
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.01
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -28.7
  v0_m_s: 13.62
  q:
  - 0.0
  - 1.0
  - 0.0
