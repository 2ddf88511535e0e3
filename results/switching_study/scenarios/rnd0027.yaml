name: rnd0027
initial:
  ego_v0_m_s: 16.83
  nv_v0_m_s: 8.23
  nv_offset_m: -22.67
nv_mpc:
  q:
  - 0.2117
  - 0.0
  - 0.7883
