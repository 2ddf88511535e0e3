name: rnd0046
initial:
  ego_v0_m_s: 15.05
  nv_v0_m_s: 23.7
  nv_offset_m: 9.77
nv_mpc:
  q:
  - 0.123
  - 0.0
  - 0.877
