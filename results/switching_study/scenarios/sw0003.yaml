name: sw0003
description: v->s on time, K = 2
initial:
  ego_v0_m_s: 12.51
nvs:
- lane: 1
  offset_m: 2.04
  v0_m_s: 13.93
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.63
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -16.66
  v0_m_s: 14.65
  q:
  - 0.0
  - 0.0
  - 1.0
