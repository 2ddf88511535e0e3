name: sw0310
description: m->aggressive on time, K = 1
initial:
  ego_v0_m_s: 13.04
nvs:
- lane: 1
  offset_m: 3.92
  v0_m_s: 12.69
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.21
    model: aggressive
