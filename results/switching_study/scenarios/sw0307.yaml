name: sw0307
description: a->aggressive on time, K = 1
initial:
  ego_v0_m_s: 9.76
nvs:
- lane: 1
  offset_m: -8.89
  v0_m_s: 11.38
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: time
    time_s: 2.31
    model: aggressive
