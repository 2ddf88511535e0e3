name: rnd0036
initial:
  ego_v0_m_s: 24.06
  nv_v0_m_s: 10.52
  nv_offset_m: -12.75
nv_mpc:
  q:
  - 0.5277
  - 0.0864
  - 0.3859
