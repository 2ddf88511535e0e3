"""Collect JointMiqp.update inputs from closed-loop runs (bnb backend)."""
import os
import pickle, sys, time, itertools
import numpy as np
from pydrake.systems.analysis import Simulator
from aimpc_drake.params import load_scenario
from aimpc_drake.diagram import build_closed_loop

def record(sc, method):
    loop = build_closed_loop(sc, method, "bnb")
    miqp = loop.ego_controller.miqp
    rec = []
    orig = miqp.update
    def upd(t0, x_ego, x_nv, ul_applied, alpha=None, ego_s_ref0=0.0, nv_s_ref0=0.0):
        rec.append(dict(t0=float(t0), x_ego=np.array(x_ego, float), x_nv=np.array(x_nv, float),
                        ul_applied=int(round(ul_applied)),
                        alpha=None if alpha is None else np.array(alpha, float),
                        ego_s_ref0=float(ego_s_ref0), nv_s_ref0=float(nv_s_ref0)))
        return orig(t0, x_ego, x_nv, ul_applied, alpha, ego_s_ref0, nv_s_ref0)
    miqp.update = upd
    sim = Simulator(loop.diagram); sim.Initialize(); sim.AdvanceTo(sc.sim.duration_s)
    return rec, miqp.mode

rng = np.random.default_rng(20240611)
variants = [dict(off=o, dve=0.0, dvn=0.0) for o in (-10, -5, 0, 5, 10)] + \
           [dict(off=0, dve=1.0, dvn=-1.0), dict(off=0, dve=-1.0, dvn=1.0),
            dict(off=5, dve=1.0, dvn=0.0), dict(off=-5, dve=0.0, dvn=1.0)]
randv = [dict(off=float(np.round(rng.uniform(-10, 10), 3)), dve=float(np.round(rng.uniform(-1, 1), 3)),
              dvn=float(np.round(rng.uniform(-1, 1), 3)), rand=True) for _ in range(12)]
jobs = [(n, v, 15) for n in "ABC" for v in variants]
jobs += [(n, v, 15) for i, v in enumerate(randv) for n in "ABC"[i % 3]]
jobs += [(n, v, 10) for n in "ABC" for v in variants[:5]]
out = []
t0 = time.time()
for name, v, N in jobs:
    base = load_scenario(name).replace(ego_mpc={"N": N})
    if True:
        ini = dict(nv_offset_m=float(v["off"]), ego_v0_m_s=base.initial.ego_v0_m_s + v["dve"],
                   nv_v0_m_s=base.nvs[0].v0_m_s + v["dvn"])
        sc = base.replace(initial=ini)
        for method in ("nonadaptive", "cv", "ca", "aimpc"):
            rec, mode = record(sc, method)
            for i, r in enumerate(rec):
                out.append(dict(scenario=name, initial=ini, method=method, mode=mode, step=i, N_run=N,
                                random_scenario=bool(v.get("rand")), **r))
            print(name, N, v, method, len(rec), f"{time.time()-t0:.1f}s", flush=True)
pickle.dump(out, open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "instances.pkl"), "wb"))
print("total", len(out))
