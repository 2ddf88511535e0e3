name: two_lanes
description: "K = 2: study A's aggressive right-lane NV (0, 1, 0) at 12 m/s beside the ego (10 m/s), plus a left-lane NV at 13 m/s 3 m behind, whose lane the ego may not enter"
initial:
  ego_v0_m_s: 10.0
nvs:
  - {lane: 1, offset_m: 0.0, v0_m_s: 12.0, q: [0.0, 1.0, 0.0]}
  - {lane: 2, offset_m: -3.0, v0_m_s: 13.0, q: [0.0, 0.5, 0.5]}
