name: sw0228
description: s->v on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 9.44
nvs:
- lane: 1
  offset_m: -6.41
  v0_m_s: 14.65
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 1.0
    - 0.0
