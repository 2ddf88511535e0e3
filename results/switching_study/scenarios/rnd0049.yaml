name: rnd0049
initial:
  ego_v0_m_s: 14.3
  nv_v0_m_s: 20.92
  nv_offset_m: -1.0
nv_mpc:
  q:
  - 0.6404
  - 0.3596
  - 0.0
