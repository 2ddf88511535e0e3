name: sw0328
description: v->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 15.37
nvs:
- lane: 1
  offset_m: 13.42
  v0_m_s: 14.35
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 4.6
    model: aggressive
