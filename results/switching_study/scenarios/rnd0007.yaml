name: rnd0007
initial:
  ego_v0_m_s: 14.41
  nv_v0_m_s: 6.23
  nv_offset_m: -4.74
nv_mpc:
  q:
  - 0.5855
  - 0.0347
  - 0.3798
