name: sw0179
description: m->a on gap_below, K = 1
initial:
  ego_v0_m_s: 14.1
nvs:
- lane: 1
  offset_m: -16.7
  v0_m_s: 14.58
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 10.2
    q:
    - 0.0
    - 0.0
    - 1.0
