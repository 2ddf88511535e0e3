name: rnd0045
initial:
  ego_v0_m_s: 7.36
  nv_v0_m_s: 19.86
  nv_offset_m: 5.04
nv_mpc:
  q:
  - 0.9205
  - 0.0
  - 0.0795
