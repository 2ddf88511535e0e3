name: rnd0014
initial:
  ego_v0_m_s: 7.26
  nv_v0_m_s: 18.66
  nv_offset_m: -23.27
nv_mpc:
  q:
  - 0.0207
  - 0.7317
  - 0.2476
