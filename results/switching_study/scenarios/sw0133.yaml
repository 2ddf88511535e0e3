name: sw0133
description: s->a on gap_below, K = 1
initial:
  ego_v0_m_s: 14.46
nvs:
- lane: 1
  offset_m: 12.28
  v0_m_s: 13.65
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.3
    q:
    - 0.0
    - 0.0
    - 1.0
