name: sw0325
description: s->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 12.53
nvs:
- lane: 1
  offset_m: -15.6
  v0_m_s: 11.57
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.1
    model: aggressive
