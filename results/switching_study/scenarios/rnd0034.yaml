name: rnd0034
initial:
  ego_v0_m_s: 11.23
  nv_v0_m_s: 9.42
  nv_offset_m: 14.81
nv_mpc:
  q:
  - 0.3043
  - 0.5593
  - 0.1364
