name: rnd0022
initial:
  ego_v0_m_s: 8.6
  nv_v0_m_s: 12.43
  nv_offset_m: 8.7
nv_mpc:
  q:
  - 0.5514
  - 0.3875
  - 0.0611
