name: sw0320
description: a->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 13.34
nvs:
- lane: 1
  offset_m: 13.83
  v0_m_s: 12.63
  q:
  - 0.0
  - 0.0
  - 1.0
  switch:
    trigger: gap_below
    gap_m: 6.0
    model: aggressive
