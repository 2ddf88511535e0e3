name: sw0298
description: m->v on time, K = 1
initial:
  ego_v0_m_s: 12.51
nvs:
- lane: 1
  offset_m: 3.48
  v0_m_s: 12.87
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.98
    q:
    - 0.0
    - 1.0
    - 0.0
