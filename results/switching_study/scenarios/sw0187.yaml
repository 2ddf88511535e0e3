name: sw0187
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 10.76
nvs:
- lane: 1
  offset_m: -4.84
  v0_m_s: 15.63
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 3.45
    q:
    - 0.0
    - 1.0
    - 0.0
