name: sw0312
description: s->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 12.58
nvs:
- lane: 1
  offset_m: 13.46
  v0_m_s: 10.9
  q:
  - 1.0
  - 0.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 5.4
    model: aggressive
