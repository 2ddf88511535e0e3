name: sw0278
description: s->m on gap_below, K = 1
initial:
  ego_v0_m_s: 10.89
nvs:
- lane: 1
  offset_m: 17.2
  v0_m_s: 14.11
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.7
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
