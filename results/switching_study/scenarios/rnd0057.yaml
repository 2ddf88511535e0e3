name: rnd0057
initial:
  ego_v0_m_s: 8.4
  nv_v0_m_s: 21.08
  nv_offset_m: 20.74
nv_mpc:
  q:
  - 0.876
  - 0.0
  - 0.124
