name: sw0304
description: v->aggressive on time, K = 1
initial:
  ego_v0_m_s: 13.68
nvs:
- lane: 1
  offset_m: 10.19
  v0_m_s: 10.83
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.18
    model: aggressive
