name: sw0213
description: m->s on gap_below, K = 2
initial:
  ego_v0_m_s: 14.84
nvs:
- lane: 1
  offset_m: -17.7
  v0_m_s: 13.17
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 11.2
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -41.08
  v0_m_s: 12.18
  q:
  - 0.0
  - 0.0
  - 1.0
