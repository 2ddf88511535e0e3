name: rnd0025
initial:
  ego_v0_m_s: 13.59
  nv_v0_m_s: 6.37
  nv_offset_m: 3.13
nv_mpc:
  q:
  - 0.2232
  - 0.4997
  - 0.2771
