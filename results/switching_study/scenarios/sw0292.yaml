name: sw0292
description: v->a on time, K = 1
initial:
  ego_v0_m_s: 14.84
nvs:
- lane: 1
  offset_m: 12.44
  v0_m_s: 15.47
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.0
    q:
    - 0.0
    - 0.0
    - 1.0
