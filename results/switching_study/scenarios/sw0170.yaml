name: sw0170
description: s->m on gap_below, K = 1
initial:
  ego_v0_m_s: 12.75
nvs:
- lane: 1
  offset_m: 12.56
  v0_m_s: 11.06
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 4.6
    q:
    - 0.3333333333333333
    - 0.3333333333333333
    - 0.3333333333333333
