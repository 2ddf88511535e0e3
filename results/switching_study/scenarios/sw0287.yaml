name: sw0287
description: m->a on gap_below, K = 1
initial:
  ego_v0_m_s: 15.8
nvs:
- lane: 1
  offset_m: 12.43
  v0_m_s: 11.82
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 5.3
    q:
    - 0.0
    - 0.0
    - 1.0
