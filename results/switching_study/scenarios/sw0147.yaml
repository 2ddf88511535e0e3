name: sw0147
description: v->s on time, K = 1
initial:
  ego_v0_m_s: 10.34
nvs:
- lane: 1
  offset_m: -8.66
  v0_m_s: 9.93
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.55
    q:
    - 1.0
    - 0.0
    - 0.0
