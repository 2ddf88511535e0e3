name: rnd0037
initial:
  ego_v0_m_s: 8.59
  nv_v0_m_s: 13.99
  nv_offset_m: 9.38
nv_mpc:
  q:
  - 0.111
  - 0.0
  - 0.889
