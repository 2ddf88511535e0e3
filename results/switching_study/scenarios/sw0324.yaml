name: sw0324
description: s->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 11.75
nvs:
- lane: 1
  offset_m: -17.0
  v0_m_s: 13.96
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 10.5
    model: aggressive
