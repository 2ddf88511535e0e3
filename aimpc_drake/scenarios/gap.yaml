name: gap
description: "K = 2: a leader 10 m ahead and a follower 12 m behind the ego in the right lane, all at 13 m/s; a gap the ego can take, no room ahead of the leader or behind the follower before the ramp ends (80 m)"
road:
  ramp_end_m: 80.0
initial:
  ego_v0_m_s: 13.0
nvs:
  - {lane: 1, offset_m: 10.0, v0_m_s: 13.0, q: [0.0, 0.5, 0.5], v_ref_m_s: 13.0}
  - {lane: 1, offset_m: -12.0, v0_m_s: 13.0, q: [0.0, 1.0, 0.0], v_ref_m_s: 13.0}
