name: rnd0008
initial:
  ego_v0_m_s: 10.9
  nv_v0_m_s: 11.83
  nv_offset_m: 20.12
nv_mpc:
  q:
  - 0.0181
  - 0.5235
  - 0.4584
