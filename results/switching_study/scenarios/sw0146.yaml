name: sw0146
description: s->m on time, K = 2
initial:
  ego_v0_m_s: 12.08
nvs:
- lane: 1
  offset_m: 11.26
  v0_m_s: 13.89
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
- lane: 1
  offset_m: -14.2
  v0_m_s: 13.35
  q:
  - 1.0
  - 0.0
  - 0.0
