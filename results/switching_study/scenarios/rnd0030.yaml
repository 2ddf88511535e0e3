name: rnd0030
initial:
  ego_v0_m_s: 13.8
  nv_v0_m_s: 23.0
  nv_offset_m: -20.96
nv_mpc:
  q:
  - 0.1999
  - 0.2334
  - 0.5667
