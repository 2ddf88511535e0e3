name: sw0208
description: v->a on gap_below, K = 1
initial:
  ego_v0_m_s: 12.25
nvs:
- lane: 1
  offset_m: -14.87
  v0_m_s: 12.65
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 4.9
    q:
    - 0.0
    - 0.0
    - 1.0
