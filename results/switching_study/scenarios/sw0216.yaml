name: sw0216
description: s->v on time, K = 2
initial:
  ego_v0_m_s: 14.85
nvs:
- lane: 1
  offset_m: -0.56
  v0_m_s: 14.63
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.22
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -18.8
  v0_m_s: 14.67
  q:
  - 0.0
  - 0.0
  - 1.0
