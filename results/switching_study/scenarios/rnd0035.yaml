name: rnd0035
initial:
  ego_v0_m_s: 15.62
  nv_v0_m_s: 17.07
  nv_offset_m: 16.72
nv_mpc:
  q:
  - 0.4314
  - 0.0
  - 0.5686
