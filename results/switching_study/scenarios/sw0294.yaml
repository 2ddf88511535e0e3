name: sw0294
description: a->s on time, K = 1
initial:
  ego_v0_m_s: 10.54
nvs:
- lane: 1
  offset_m: 3.06
  v0_m_s: 10.97
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 1.47
    q:
    - 1.0
    - 0.0
    - 0.0
