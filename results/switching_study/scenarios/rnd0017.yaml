name: rnd0017
initial:
  ego_v0_m_s: 21.74
  nv_v0_m_s: 20.61
  nv_offset_m: -19.06
nv_mpc:
  q:
  - 0.288
  - 0.2713
  - 0.4407
