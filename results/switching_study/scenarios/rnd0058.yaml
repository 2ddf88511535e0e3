name: rnd0058
initial:
  ego_v0_m_s: 19.83
  nv_v0_m_s: 7.45
  nv_offset_m: 8.0
nv_mpc:
  q:
  - 0.1322
  - 0.8206
  - 0.0472
