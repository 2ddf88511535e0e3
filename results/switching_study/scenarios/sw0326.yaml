name: sw0326
description: s->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 14.71
nvs:
- lane: 1
  offset_m: -13.54
  v0_m_s: 11.67
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 6.5
    model: aggressive
