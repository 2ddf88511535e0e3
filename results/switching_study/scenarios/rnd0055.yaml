name: rnd0055
initial:
  ego_v0_m_s: 12.28
  nv_v0_m_s: 17.25
  nv_offset_m: 23.25
nv_mpc:
  q:
  - 0.6066
  - 0.3826
  - 0.0108
