name: rnd0033
initial:
  ego_v0_m_s: 10.35
  nv_v0_m_s: 10.67
  nv_offset_m: -11.39
nv_mpc:
  q:
  - 0.0161
  - 0.0
  - 0.9839
