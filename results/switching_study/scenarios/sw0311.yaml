name: sw0311
description: m->aggressive on time, K = 1
initial:
  ego_v0_m_s: 10.63
nvs:
- lane: 1
  offset_m: -8.56
  v0_m_s: 9.74
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 3.1
    model: aggressive
