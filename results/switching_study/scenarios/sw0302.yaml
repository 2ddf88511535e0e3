name: sw0302
description: s->aggressive on time, K = 1
initial:
  ego_v0_m_s: 14.39
nvs:
- lane: 1
  offset_m: -4.09
  v0_m_s: 11.07
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 3.59
    model: aggressive
