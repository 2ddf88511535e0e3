name: sw0035
description: m->a on gap_below, K = 1
initial:
  ego_v0_m_s: 12.11
nvs:
- lane: 1
  offset_m: -13.11
  v0_m_s: 11.21
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 5.6
    q:
    - 0.0
    - 0.0
    - 1.0
