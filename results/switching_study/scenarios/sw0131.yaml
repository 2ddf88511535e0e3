name: sw0131
description: m->a on ego_crosses_line, K = 1
initial:
  ego_v0_m_s: 12.21
nvs:
- lane: 1
  offset_m: 9.49
  v0_m_s: 11.64
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: ego_crosses_line
    q:
    - 0.0
    - 0.0
    - 1.0
