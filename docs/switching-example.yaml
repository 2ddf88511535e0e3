# An NV that changes its nature mid-run (docs/scenario-file.md, docs/switching.md).
name: switching-example
description: "NV 1 tracks its speed, then from t = 2 s keeps its acceleration small"
initial: {ego_v0_m_s: 10.0, nv_v0_m_s: 12.0, nv_offset_m: -5.0}
nv_mpc: {q: [0.0, 1.0, 0.0]}
nv_switch: {trigger: time, time_s: 2.0, q: [0.0, 0.0, 1.0]}
estimator: {fit: receding, change: shrink}
