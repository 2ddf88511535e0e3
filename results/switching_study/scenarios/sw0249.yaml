name: sw0249
description: m->s on gap_below, K = 1
initial:
  ego_v0_m_s: 9.57
nvs:
- lane: 1
  offset_m: -18.0
  v0_m_s: 13.1
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 11.5
    q:
    - 1.0
    - 0.0
    - 0.0
