name: rnd0005
initial:
  ego_v0_m_s: 20.69
  nv_v0_m_s: 20.61
  nv_offset_m: -1.74
nv_mpc:
  q:
  - 0.0
  - 0.0
  - 1.0
