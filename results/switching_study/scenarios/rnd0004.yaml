name: rnd0004
initial:
  ego_v0_m_s: 7.06
  nv_v0_m_s: 22.83
  nv_offset_m: -15.97
nv_mpc:
  q:
  - 0.4069
  - 0.0
  - 0.5931
