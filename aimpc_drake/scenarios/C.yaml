name: C
description: "Paper simulation C: moderate NV (0, 0.5, 0.5); ego 10 m/s, NV 10 m/s"
nv_mpc:
  q: [0.0, 0.5, 0.5]
initial:
  ego_v0_m_s: 10.0
  nv_v0_m_s: 10.0
paper_result:
  nonadaptive: "Ego unable to merge"
  aimpc: "Ego merges behind"
