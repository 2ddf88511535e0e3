name: platoon
description: "K = 3: a platoon of three cars in the right lane 18 m apart (1.5 s at 12 m/s), the ego beside the middle one; two gaps, the ego must choose"
initial:
  ego_v0_m_s: 12.0
nvs:
  - {lane: 1, offset_m: 14.0, v0_m_s: 12.0, q: [0.0, 1.0, 0.0], v_ref_m_s: 12.0}
  - {lane: 1, offset_m: -4.0, v0_m_s: 12.0, q: [0.0, 0.5, 0.5], v_ref_m_s: 12.0}
  - {lane: 1, offset_m: -22.0, v0_m_s: 12.0, q: [0.0, 0.0, 1.0], v_ref_m_s: 12.0}
