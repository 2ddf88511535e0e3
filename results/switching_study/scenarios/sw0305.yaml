name: sw0305
description: v->aggressive on time, K = 1
initial:
  ego_v0_m_s: 10.16
nvs:
- lane: 1
  offset_m: -1.43
  v0_m_s: 8.27
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.22
    model: aggressive
