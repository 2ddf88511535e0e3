name: rnd0041
initial:
  ego_v0_m_s: 21.62
  nv_v0_m_s: 10.65
  nv_offset_m: -22.64
nv_mpc:
  q:
  - 0.0173
  - 0.1658
  - 0.8169
