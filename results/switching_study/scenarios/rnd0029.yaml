name: rnd0029
initial:
  ego_v0_m_s: 7.64
  nv_v0_m_s: 6.22
  nv_offset_m: -9.25
nv_mpc:
  q:
  - 0.1825
  - 0.3475
  - 0.47
