name: sw0007
description: a->v on time, K = 1
initial:
  ego_v0_m_s: 10.22
nvs:
- lane: 1
  offset_m: 10.25
  v0_m_s: 9.26
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.59
    q:
    - 0.0
    - 1.0
    - 0.0
