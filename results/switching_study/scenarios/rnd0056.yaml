name: rnd0056
initial:
  ego_v0_m_s: 16.57
  nv_v0_m_s: 8.3
  nv_offset_m: -18.42
nv_mpc:
  q:
  - 0.2112
  - 0.2798
  - 0.509
