name: rnd0040
initial:
  ego_v0_m_s: 10.96
  nv_v0_m_s: 16.56
  nv_offset_m: 22.8
nv_mpc:
  q:
  - 0.1473
  - 0.7864
  - 0.0663
