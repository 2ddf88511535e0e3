name: sw0313
description: s->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 11.6
nvs:
- lane: 1
  offset_m: 14.42
  v0_m_s: 14.92
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 7.9
    model: aggressive
