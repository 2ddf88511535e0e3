name: hil
description: "The paper authors' human-in-the-loop scenario: a truck stands in the ego's lane at s = 50 m, so the ego's lane ends 10 m before it (the authors' planner keeps the ego 10 m behind the truck in its lane); the NV in the target lane starts 1.5 m behind the ego, as the people in the logs did (median), both slow; NV reference speed 5.5 m/s, the logs' median human speed"
road:
  ramp_end_m: 40.0
initial:
  ego_s0_m: 15.0
  ego_v0_m_s: 2.4
  nv_offset_m: -1.5
  nv_v0_m_s: 2.0
nv_mpc:
  q: [0.0, 0.5, 0.5]
  v_ref_m_s: 5.5
