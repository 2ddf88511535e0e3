name: rnd0006
initial:
  ego_v0_m_s: 12.55
  nv_v0_m_s: 23.74
  nv_offset_m: 1.83
nv_mpc:
  q:
  - 0.6898
  - 0.0
  - 0.3102
