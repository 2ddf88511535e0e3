name: rnd0002
initial:
  ego_v0_m_s: 19.4
  nv_v0_m_s: 5.46
  nv_offset_m: -7.35
nv_mpc:
  q:
  - 0.0
  - 1.0
  - 0.0
