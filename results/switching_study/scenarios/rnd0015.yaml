name: rnd0015
initial:
  ego_v0_m_s: 13.11
  nv_v0_m_s: 9.13
  nv_offset_m: -23.78
nv_mpc:
  q:
  - 0.0
  - 1.0
  - 0.0
