name: sw0218
description: s->m on time, K = 1
initial:
  ego_v0_m_s: 9.42
nvs:
- lane: 1
  offset_m: 10.9
  v0_m_s: 11.63
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: time
    time_s: 2.99
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
