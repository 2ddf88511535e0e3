name: sw0321
description: m->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 15.77
nvs:
- lane: 1
  offset_m: 14.67
  v0_m_s: 13.97
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 7.9
    model: aggressive
