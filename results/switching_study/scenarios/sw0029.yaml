name: sw0029
description: v->m on gap_below, K = 1
initial:
  ego_v0_m_s: 9.98
nvs:
- lane: 1
  offset_m: 14.68
  v0_m_s: 10.22
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 7.9
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
