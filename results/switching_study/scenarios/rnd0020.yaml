name: rnd0020
initial:
  ego_v0_m_s: 14.85
  nv_v0_m_s: 20.84
  nv_offset_m: 0.54
nv_mpc:
  q:
  - 0.0066
  - 0.9934
  - 0.0
