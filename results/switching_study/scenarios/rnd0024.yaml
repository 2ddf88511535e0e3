name: rnd0024
initial:
  ego_v0_m_s: 24.34
  nv_v0_m_s: 12.04
  nv_offset_m: -21.76
nv_mpc:
  q:
  - 0.5983
  - 0.2994
  - 0.1023
