name: sw0068
description: a->m on gap_below, K = 1
initial:
  ego_v0_m_s: 13.62
nvs:
- lane: 1
  offset_m: 17.9
  v0_m_s: 12.85
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 11.4
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
