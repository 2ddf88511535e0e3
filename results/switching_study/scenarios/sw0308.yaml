name: sw0308
description: a->aggressive on time, K = 1
initial:
  ego_v0_m_s: 9.49
nvs:
- lane: 1
  offset_m: -12.33
  v0_m_s: 9.52
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 3.02
    model: aggressive
