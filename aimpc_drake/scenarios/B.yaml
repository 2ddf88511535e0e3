name: B
description: "Paper simulation B: conservative NV (0, 0, 1); ego 11 m/s, NV 10 m/s"
nv_mpc:
  q: [0.0, 0.0, 1.0]
initial:
  ego_v0_m_s: 11.0
  nv_v0_m_s: 10.0
paper_result:
  nonadaptive: "Ego merges ahead but jerky"
  aimpc: "Ego merges ahead, smoother"
