name: sw0173
description: v->m on gap_below, K = 1
initial:
  ego_v0_m_s: 15.1
nvs:
- lane: 1
  offset_m: 14.62
  v0_m_s: 15.11
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 8.0
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
