name: sw0071
description: m->a on gap_below, K = 1
initial:
  ego_v0_m_s: 12.37
nvs:
- lane: 1
  offset_m: 13.92
  v0_m_s: 11.38
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 5.1
    q:
    - 0.0
    - 0.0
    - 1.0
