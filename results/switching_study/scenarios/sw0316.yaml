name: sw0316
description: v->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 14.24
nvs:
- lane: 1
  offset_m: 14.25
  v0_m_s: 10.18
  q:
  - 0.0
  - 1.0
  - 0.0
  switch:
    trigger: gap_below
    gap_m: 7.6
    model: aggressive
