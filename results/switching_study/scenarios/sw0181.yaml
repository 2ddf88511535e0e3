name: sw0181
description: s->a on time, K = 2
initial:
  ego_v0_m_s: 14.95
nvs:
- lane: 1
  offset_m: -5.16
  v0_m_s: 13.94
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.15
    q:
    - 0.0
    - 0.0
    - 1.0
- lane: 1
  offset_m: -28.81
  v0_m_s: 12.95
  q:
  - 0.0
  - 1.0
  - 0.0
