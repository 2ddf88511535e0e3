name: rnd0028
initial:
  ego_v0_m_s: 10.0
  nv_v0_m_s: 24.46
  nv_offset_m: 12.56
nv_mpc:
  q:
  - 0.1506
  - 0.7051
  - 0.1443
