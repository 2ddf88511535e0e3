"""Re-solve instances with own gurobipy with presolve settings varied: Gurobi's presolve
aggregation is what gives the wrong 'optimal' answers.  Usage: recheck.py results.pkl [n_random]"""
import os
import pickle, numpy as np, sys, json
src = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "audit.py")).read().split("# --------------------------------------------------------------------------- instances")[0]
src = src.replace("m.Params.TimeLimit = time_limit", "m.Params.TimeLimit = time_limit\n        for _k, _v in EXTRA.items(): m.setParam(_k, _v)")
src = src.replace("def own_gurobi(prog, elim_idx, time_limit=60.0):", "def own_gurobi(prog, elim_idx, time_limit=60.0, EXTRA={}):")
exec(src)
def rel(a, b): return (a - b) / max(1.0, abs(b))
R = pickle.load(open(sys.argv[1], "rb"))
nrand = int(sys.argv[2]) if len(sys.argv) > 2 else 200
rng = np.random.default_rng(3)
bad = [r for r in R if "bnb_cost" in r and "own_cost" in r and abs(rel(r["bnb_cost"], r["own_cost"])) > 1e-6]
ok = [r for r in R if r not in bad]
sample = bad + [ok[i] for i in rng.choice(len(ok), min(nrand, len(ok)), replace=False)]
models = {}
out = []
for r in sample:
    key = (r["scenario"], r["mode"], r["N"])
    if key not in models:
        sc = load_scenario(r["scenario"]).replace(ego_mpc={"N": r["N"]})
        m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, r["mode"])
        xe = np.arange(m._slices["xe"].start, m._slices["xe"].stop).reshape(5, r["N"] + 1)
        models[key] = (m, Checker(m.prog), np.concatenate([xe[3, 1:], xe[4, 1:]]))
    m, chk, elim = models[key]
    m.update(r["t0"], np.array(r["x_ego"]), np.array(r["x_nv"]), r["ul_applied"],
             None if r["alpha"] is None else np.array(r["alpha"]), r["ego_s_ref0"], r["nv_s_ref0"])
    row = dict(k=r["k"], N=r["N"], tag=r["tag"], was_bad=r in bad, bnb=r.get("bnb_cost"), own_default=r.get("own_cost"),
               bnb_status=r["bnb_status"])
    for name, ex in (("agg0", {"Aggregate": 0}), ("pre0", {"Presolve": 0})):
        o = own_gurobi(m.prog, elim, EXTRA=ex)
        row[name + "_status"] = o["status"]
        row[name] = chk.cost(o["x"]) if o["x"] is not None else None
        row[name + "_bound"] = o["bound"]
    out.append(row)
def agree(a, b): return (a is None and b is None) or (a is not None and b is not None and abs(rel(a, b)) <= 1e-6)
print("re-checked", len(out), "of which previously mismatching", len(bad))
for name in ("agg0", "pre0"):
    dis = [o for o in out if not agree(o["bnb"], o[name])]
    print(f"{name}: disagreements with bnb: {len(dis)}; max |rel| = "
          f"{max((abs(rel(o['bnb'], o[name])) for o in out if o['bnb'] is not None and o[name] is not None), default=0):.2e}")
    for o in dis: print("   ", o)
for o in out:
    if o["was_bad"]:
        print(f"k={o['k']} N={o['N']} bnb={o['bnb']:.6f} own(default presolve)={o['own_default']:.6f} "
              f"own(Aggregate=0)={o['agg0']:.6f} own(Presolve=0)={o['pre0']:.6f}")
json.dump(out, open(sys.argv[1].replace(".pkl", "_recheck.json"), "w"), indent=1, default=float)
