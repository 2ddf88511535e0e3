name: sw0300
description: s->aggressive on time, K = 1
initial:
  ego_v0_m_s: 15.46
nvs:
- lane: 1
  offset_m: 7.34
  v0_m_s: 11.41
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.43
    model: aggressive
