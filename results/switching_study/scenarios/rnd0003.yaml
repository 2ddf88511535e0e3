name: rnd0003
initial:
  ego_v0_m_s: 5.83
  nv_v0_m_s: 15.1
  nv_offset_m: 17.68
nv_mpc:
  q:
  - 1.0
  - 0.0
  - 0.0
