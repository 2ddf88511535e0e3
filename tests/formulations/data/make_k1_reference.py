# Run at commit ea97dad (before the K-NV formulation): python tests/formulations/data/make_k1_reference.py OUT.json
"""Record today's (single-NV) plans on closed-loop instances, for the K = 1 regression test."""
import json, sys
import numpy as np
from aimpc_drake.cli.bench import record_instances
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb

out = []
for name, method in (("A", "aimpc"), ("B", "aimpc"), ("C", "cv")):
    sc = load_scenario(name)
    insts = record_instances(name, steps=20, method=method)
    for mode in (("joint", "cv", "ca") if name == "A" else ("joint",) if method != "cv" else ("cv",)):
        m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, mode)
        for i in range(0, len(insts), 3):
            inst = dict(insts[i])
            if mode != "joint":
                inst["alpha"] = None
            upd = m.update(**inst)
            r = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
            rec = {"scenario": name, "mode": mode,
                   "inputs": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in inst.items()},
                   "status": r.status,
                   "cost": float(r.get_optimal_cost()) if r.is_success() else None,
                   "x": r.get_x_val().tolist() if r.is_success() else None}
            out.append(rec)
json.dump(out, open(sys.argv[1], "w"))
print(len(out), [o["status"] for o in out])
