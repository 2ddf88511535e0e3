name: sw0323
description: m->aggressive on gap_below, K = 1
initial:
  ego_v0_m_s: 13.63
nvs:
- lane: 1
  offset_m: 14.15
  v0_m_s: 11.41
  q:
  - 0.3333333333333333
  - 0.3333333333333333
  - 0.3333333333333333
  switch:
    trigger: gap_below
    gap_m: 4.3
    model: aggressive
