name: rnd0031
initial:
  ego_v0_m_s: 18.21
  nv_v0_m_s: 23.75
  nv_offset_m: 7.24
nv_mpc:
  q:
  - 0.1024
  - 0.7691
  - 0.1285
