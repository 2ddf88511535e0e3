name: sw0268
description: v->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 10.52
nvs:
- lane: 1
  offset_m: -0.56
  v0_m_s: 9.09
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
