name: A
description: "Paper simulation A: aggressive NV (0, 1, 0); ego 10 m/s, NV 12 m/s"
nv_mpc:
  q: [0.0, 1.0, 0.0]
initial:
  ego_v0_m_s: 10.0
  nv_v0_m_s: 12.0
paper_result:
  cv: "Ego unable to merge"
  ca: "Ego unable to merge"
  aimpc: "Ego merges behind, 46.6 % less hindrance"
