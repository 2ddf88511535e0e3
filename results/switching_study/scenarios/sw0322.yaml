name: sw0322
description: m->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 12.7
nvs:
- lane: 1
  offset_m: -16.0
  v0_m_s: 13.53
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 9.5
    model: aggressive
