name: sw0063
description: v->s on gap_below, K = 1
initial:
  ego_v0_m_s: 8.94
nvs:
- lane: 1
  offset_m: -14.49
  v0_m_s: 11.16
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.1
    q:
    - 1.0
    - 0.0
    - 0.0
