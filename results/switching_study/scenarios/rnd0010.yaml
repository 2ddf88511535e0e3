name: rnd0010
initial:
  ego_v0_m_s: 15.43
  nv_v0_m_s: 6.33
  nv_offset_m: 19.94
nv_mpc:
  q:
  - 0.0
  - 1.0
  - 0.0
