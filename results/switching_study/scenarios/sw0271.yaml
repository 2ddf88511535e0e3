name: sw0271
description: a->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 13.46
nvs:
- lane: 1
  offset_m: 9.54
  v0_m_s: 12.63
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
