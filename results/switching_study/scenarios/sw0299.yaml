name: sw0299
description: m->a on time, K = 1
initial:
  ego_v0_m_s: 9.63
nvs:
- lane: 1
  offset_m: -4.65
  v0_m_s: 8.82
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.63
    q:
    - 0.0
    - 0.0
    - 1.0
