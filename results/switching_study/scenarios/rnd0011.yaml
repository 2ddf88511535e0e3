name: rnd0011
initial:
  ego_v0_m_s: 13.43
  nv_v0_m_s: 10.28
  nv_offset_m: 20.96
nv_mpc:
  q:
  - 0.0741
  - 0.311
  - 0.6149
