name: rnd0050
initial:
  ego_v0_m_s: 12.33
  nv_v0_m_s: 6.9
  nv_offset_m: -3.72
nv_mpc:
  q:
  - 0.6097
  - 0.1501
  - 0.2402
