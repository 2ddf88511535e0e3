name: rnd0021
initial:
  ego_v0_m_s: 10.87
  nv_v0_m_s: 5.74
  nv_offset_m: 7.73
nv_mpc:
  q:
  - 0.0
  - 1.0
  - 0.0
