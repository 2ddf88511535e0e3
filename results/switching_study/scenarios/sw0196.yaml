name: sw0196
description: v->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 13.49
nvs:
- lane: 1
  offset_m: -0.97
  v0_m_s: 14.18
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
