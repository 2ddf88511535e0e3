name: sw0169
description: s->a on gap_below, K = 1
initial:
  ego_v0_m_s: 14.08
nvs:
- lane: 1
  offset_m: 17.0
  v0_m_s: 13.62
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.5
    q:
    - 0.0
    - 0.0
    - 1.0
