name: rnd0012
initial:
  ego_v0_m_s: 16.48
  nv_v0_m_s: 8.16
  nv_offset_m: -6.59
nv_mpc:
  q:
  - 0.6173
  - 0.2015
  - 0.1812
