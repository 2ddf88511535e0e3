name: sw0329
description: v->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 11.39
nvs:
- lane: 1
  offset_m: -16.4
  v0_m_s: 12.92
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.9
    model: aggressive
