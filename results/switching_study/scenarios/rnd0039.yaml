name: rnd0039
initial:
  ego_v0_m_s: 20.97
  nv_v0_m_s: 23.27
  nv_offset_m: 4.82
nv_mpc:
  q:
  - 0.6064
  - 0.0167
  - 0.3769
