name: sw0036
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 9.41
nvs:
- lane: 1
  offset_m: -2.39
  v0_m_s: 11.15
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.11
    q:
    - 0.0
    - 1.0
    - 0.0
