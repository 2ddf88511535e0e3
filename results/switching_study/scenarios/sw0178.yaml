name: sw0178
description: m->v on gap_below, K = 2
initial:
  ego_v0_m_s: 14.93
nvs:
- lane: 1
  offset_m: -16.8
  v0_m_s: 14.13
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 10.3
    q:
    - 0.0
    - 1.0
    - 0.0
- lane: 1
  offset_m: -32.45
  v0_m_s: 13.62
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
