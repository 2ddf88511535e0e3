name: sw0041
description: v->m on time, K = 2
initial:
  ego_v0_m_s: 14.85
nvs:
- lane: 1
  offset_m: -4.99
  v0_m_s: 15.51
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.26
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
- lane: 1
  offset_m: -33.23
  v0_m_s: 14.63
  q:
  - 1.0
  - 0.0
  - 0.0
