name: sw0315
description: v->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 8.02
nvs:
- lane: 1
  offset_m: -15.4
  v0_m_s: 10.87
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 8.9
    model: aggressive
