name: rnd0043
initial:
  ego_v0_m_s: 12.66
  nv_v0_m_s: 19.57
  nv_offset_m: 14.8
nv_mpc:
  q:
  - 0.3509
  - 0.4547
  - 0.1944
