name: rnd0009
initial:
  ego_v0_m_s: 10.03
  nv_v0_m_s: 10.43
  nv_offset_m: -10.35
nv_mpc:
  q:
  - 0.1708
  - 0.8292
  - 0.0
