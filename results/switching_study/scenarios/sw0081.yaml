name: sw0081
description: m->s on time, K = 1
initial:
  ego_v0_m_s: 9.84
nvs:
- lane: 1
  offset_m: -3.83
  v0_m_s: 13.63
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.91
    q:
    - 1.0
    - 0.0
    - 0.0
