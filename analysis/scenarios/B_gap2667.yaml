# Study B with a smaller gap (2 (L + gap) < v_max dt: side flips possible).
name: B_gap2667
description: "Study B (conservative NV), ego_mpc.gap_m 2.667 instead of 3.0"
nv_mpc:
  q: [0.0, 0.0, 1.0]
initial:
  ego_v0_m_s: 11.0
  nv_v0_m_s: 10.0
ego_mpc:
  gap_m: 2.667
