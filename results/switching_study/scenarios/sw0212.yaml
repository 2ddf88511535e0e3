name: sw0212
description: a->m on gap_below, K = 1
initial:
  ego_v0_m_s: 12.47
nvs:
- lane: 1
  offset_m: -16.0
  v0_m_s: 10.32
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 9.5
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
