name: rnd0038
initial:
  ego_v0_m_s: 23.15
  nv_v0_m_s: 21.84
  nv_offset_m: -20.37
nv_mpc:
  q:
  - 0.1754
  - 0.3312
  - 0.4934
