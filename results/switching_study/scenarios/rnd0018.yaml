name: rnd0018
initial:
  ego_v0_m_s: 15.72
  nv_v0_m_s: 8.32
  nv_offset_m: 8.12
nv_mpc:
  q:
  - 0.1207
  - 0.5445
  - 0.3348
