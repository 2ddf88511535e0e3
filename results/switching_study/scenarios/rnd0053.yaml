name: rnd0053
initial:
  ego_v0_m_s: 16.11
  nv_v0_m_s: 6.27
  nv_offset_m: 4.0
nv_mpc:
  q:
  - 0.0255
  - 0.0087
  - 0.9658
