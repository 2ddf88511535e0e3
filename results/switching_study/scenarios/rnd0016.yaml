name: rnd0016
initial:
  ego_v0_m_s: 24.66
  nv_v0_m_s: 18.9
  nv_offset_m: -2.96
nv_mpc:
  q:
  - 0.8202
  - 0.0
  - 0.1798
