name: rnd0013
initial:
  ego_v0_m_s: 23.43
  nv_v0_m_s: 5.76
  nv_offset_m: -22.0
nv_mpc:
  q:
  - 0.2568
  - 0.0
  - 0.7432
