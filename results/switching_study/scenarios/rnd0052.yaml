name: rnd0052
initial:
  ego_v0_m_s: 13.48
  nv_v0_m_s: 15.75
  nv_offset_m: 13.61
nv_mpc:
  q:
  - 0.3206
  - 0.6152
  - 0.0642
