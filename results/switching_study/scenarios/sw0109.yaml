name: sw0109
description: s->a on time, K = 1
initial:
  ego_v0_m_s: 11.72
nvs:
- lane: 1
  offset_m: -12.35
  v0_m_s: 11.49
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 1.93
    q:
    - 0.0
    - 0.0
    - 1.0
