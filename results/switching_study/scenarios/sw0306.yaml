name: sw0306
description: a->aggressive on time, K = 1
initial:
  ego_v0_m_s: 14.47
nvs:
- lane: 1
  offset_m: -12.53
  v0_m_s: 15.43
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.72
    model: aggressive
