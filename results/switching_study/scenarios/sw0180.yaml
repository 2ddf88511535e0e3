name: sw0180
description: s->v on time, K = 1
initial:
  ego_v0_m_s: 9.13
nvs:
- lane: 1
  offset_m: -11.54
  v0_m_s: 13.53
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.35
    q:
    - 0.0
    - 1.0
    - 0.0
