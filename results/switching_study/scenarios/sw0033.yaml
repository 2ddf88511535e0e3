name: sw0033
description: m->s on gap_below, K = 1
initial:
  ego_v0_m_s: 14.26
nvs:
- lane: 1
  offset_m: -15.9
  v0_m_s: 15.77
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 9.4
    q:
    - 1.0
    - 0.0
    - 0.0
