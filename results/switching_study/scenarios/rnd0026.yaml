name: rnd0026
initial:
  ego_v0_m_s: 22.2
  nv_v0_m_s: 19.58
  nv_offset_m: 16.12
nv_mpc:
  q:
  - 0.5336
  - 0.2984
  - 0.168
