name: sw0317
description: v->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 11.8
nvs:
- lane: 1
  offset_m: 15.8
  v0_m_s: 11.59
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 9.3
    model: aggressive
