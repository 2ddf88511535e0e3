name: rnd0054
initial:
  ego_v0_m_s: 22.62
  nv_v0_m_s: 22.51
  nv_offset_m: -15.02
nv_mpc:
  q:
  - 0.0
  - 0.0
  - 1.0
