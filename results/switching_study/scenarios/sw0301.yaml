name: sw0301
description: s->aggressive on time, K = 1
initial:
  ego_v0_m_s: 15.87
nvs:
- lane: 1
  offset_m: -12.84
  v0_m_s: 10.21
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.87
    model: aggressive
