name: rnd0048
initial:
  ego_v0_m_s: 23.72
  nv_v0_m_s: 16.22
  nv_offset_m: -14.95
nv_mpc:
  q:
  - 0.0
  - 0.209
  - 0.791
