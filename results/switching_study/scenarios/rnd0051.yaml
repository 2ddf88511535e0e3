name: rnd0051
initial:
  ego_v0_m_s: 13.14
  nv_v0_m_s: 8.29
  nv_offset_m: 16.8
nv_mpc:
  q:
  - 0.7646
  - 0.0
  - 0.2354
