name: rnd0059
initial:
  ego_v0_m_s: 13.33
  nv_v0_m_s: 6.22
  nv_offset_m: 16.12
nv_mpc:
  q:
  - 0.0
  - 0.3098
  - 0.6902
