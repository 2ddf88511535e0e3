name: sw0254
description: s->m on time, K = 1
initial:
  ego_v0_m_s: 8.8
nvs:
- lane: 1
  offset_m: -1.66
  v0_m_s: 10.79
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.44
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
