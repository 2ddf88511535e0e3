name: sw0067
description: a->v on gap_below, K = 1
initial:
  ego_v0_m_s: 10.5
nvs:
- lane: 1
  offset_m: 14.22
  v0_m_s: 12.3
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 7.4
    q:
    - 0.0
    - 1.0
    - 0.0
