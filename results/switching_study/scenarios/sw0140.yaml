name: sw0140
description: a->m on gap_below, K = 1
initial:
  ego_v0_m_s: 10.48
nvs:
- lane: 1
  offset_m: -18.1
  v0_m_s: 12.91
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 11.6
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
