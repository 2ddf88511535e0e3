name: sw0091
description: a->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.44
nvs:
- lane: 1
  offset_m: -2.06
  v0_m_s: 14.79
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
