name: rnd0044
initial:
  ego_v0_m_s: 17.08
  nv_v0_m_s: 19.47
  nv_offset_m: 23.43
nv_mpc:
  q:
  - 0.5065
  - 0.1344
  - 0.3591
