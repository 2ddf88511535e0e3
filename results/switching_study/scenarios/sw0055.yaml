name: sw0055
description: a->v on ego_crosses_line, K = 2
initial:
  ego_v0_m_s: 15.41
nvs:
- lane: 1
  offset_m: -12.57
  v0_m_s: 8.49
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
- lane: 1
  offset_m: -37.95
  v0_m_s: 8.19
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
