name: sw0284
description: a->m on gap_below, K = 1
initial:
  ego_v0_m_s: 12.45
nvs:
- lane: 1
  offset_m: 15.3
  v0_m_s: 11.91
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 8.8
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
