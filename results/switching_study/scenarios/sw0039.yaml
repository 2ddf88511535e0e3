name: sw0039
description: v->s on time, K = 1
initial:
  ego_v0_m_s: 13.01
nvs:
- lane: 1
  offset_m: 0.52
  v0_m_s: 13.56
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.78
    q:
    - 1.0
    - 0.0
    - 0.0
