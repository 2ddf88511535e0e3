name: sw0303
description: v->aggressive on time, K = 1
initial:
  ego_v0_m_s: 12.01
nvs:
- lane: 1
  offset_m: 14.13
  v0_m_s: 13.69
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.14
    model: aggressive
