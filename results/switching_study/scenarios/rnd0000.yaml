name: rnd0000
initial:
  ego_v0_m_s: 11.85
  nv_v0_m_s: 7.09
  nv_offset_m: 8.91
nv_mpc:
  q:
  - 0.0
  - 1.0
  - 0.0
