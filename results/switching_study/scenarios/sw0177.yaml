name: sw0177
description: m->s on gap_below, K = 1
initial:
  ego_v0_m_s: 15.64
nvs:
- lane: 1
  offset_m: -15.4
  v0_m_s: 10.38
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 8.9
    q:
    - 1.0
    - 0.0
    - 0.0
