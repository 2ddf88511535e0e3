name: sw0069
description: m->s on gap_below, K = 2
initial:
  ego_v0_m_s: 10.18
nvs:
- lane: 1
  offset_m: -17.6
  v0_m_s: 12.6
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 11.1
    q:
    - 1.0
    - 0.0
    - 0.0
- lane: 1
  offset_m: -34.63
  v0_m_s: 12.07
  q:
  - 1.0
  - 0.0
  - 0.0
