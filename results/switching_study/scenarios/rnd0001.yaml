name: rnd0001
initial:
  ego_v0_m_s: 22.7
  nv_v0_m_s: 6.51
  nv_offset_m: -1.22
nv_mpc:
  q:
  - 0.0
  - 0.0
  - 1.0
