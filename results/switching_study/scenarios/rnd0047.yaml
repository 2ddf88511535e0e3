name: rnd0047
initial:
  ego_v0_m_s: 17.58
  nv_v0_m_s: 17.49
  nv_offset_m: 1.32
nv_mpc:
  q:
  - 0.6275
  - 0.3725
  - 0.0
