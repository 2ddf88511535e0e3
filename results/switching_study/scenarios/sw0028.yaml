name: sw0028
description: v->a on gap_below, K = 1
initial:
  ego_v0_m_s: 12.27
nvs:
- lane: 1
  offset_m: 16.2
  v0_m_s: 10.64
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.7
    q:
    - 0.0
    - 0.0
    - 1.0
