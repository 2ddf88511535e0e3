name: rnd0019
initial:
  ego_v0_m_s: 18.33
  nv_v0_m_s: 14.35
  nv_offset_m: 16.94
nv_mpc:
  q:
  - 0.0469
  - 0.4166
  - 0.5365
