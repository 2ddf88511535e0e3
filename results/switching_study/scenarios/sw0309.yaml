name: sw0309
description: m->aggressive on time, K = 1
initial:
  ego_v0_m_s: 15.27
nvs:
- lane: 1
  offset_m: 14.09
  v0_m_s: 11.05
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: time
    time_s: 2.24
    model: aggressive
