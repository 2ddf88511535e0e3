name: rnd0042
initial:
  ego_v0_m_s: 13.53
  nv_v0_m_s: 19.67
  nv_offset_m: 21.71
nv_mpc:
  q:
  - 0.2033
  - 0.6529
  - 0.1438
