name: rnd0032
initial:
  ego_v0_m_s: 10.86
  nv_v0_m_s: 20.13
  nv_offset_m: -1.7
nv_mpc:
  q:
  - 0.3234
  - 0.5962
  - 0.0804
