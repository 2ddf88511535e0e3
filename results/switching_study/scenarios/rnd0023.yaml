name: rnd0023
initial:
  ego_v0_m_s: 19.0
  nv_v0_m_s: 13.51
  nv_offset_m: 9.78
nv_mpc:
  q:
  - 0.4709
  - 0.4545
  - 0.0746
