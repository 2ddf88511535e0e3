"""Stress: perturbed closed-loop states (not visited), bnb vs own gurobipy (MIPGap 0) and seam gurobipy.
Run after audit.py (reuses its functions by exec of the helper part)."""
import os
import sys, time, pickle, numpy as np
src = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "audit.py")).read().split("# --------------------------------------------------------------------------- instances")[0]
exec(src)
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
inst_all = pickle.load(open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "instances.pkl"), "rb"))
rng = np.random.default_rng(11)
NSTRESS = int(sys.argv[1]) if len(sys.argv) > 1 else 600
models = {}
def get_model(scen, mode, N):
    key = (scen, mode, N)
    if key not in models:
        sc = load_scenario(scen).replace(ego_mpc={"N": N})
        m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, mode)
        sl = m._slices
        xe = np.arange(sl["xe"].start, sl["xe"].stop).reshape(5, N + 1)
        models[key] = (m, Checker(m.prog), np.concatenate([xe[3, 1:], xe[4, 1:]]))
    return models[key]
results = []
t_start = time.time()
for k in range(NSTRESS):
    r = dict(inst_all[rng.integers(len(inst_all))])
    N = 15 if k % 3 else 10
    xe = r["x_ego"].copy(); xn = r["x_nv"].copy()
    xe[0] += rng.uniform(-15, 15); xe[0] = min(xe[0], 88.0)
    xe[1] = float(np.clip(xe[1] + rng.uniform(-3, 3), 0.0, 20.0)); xe[2] += rng.uniform(-1, 1)
    if rng.random() < 0.5:
        xe[3] = rng.uniform(-0.05, 1.05); xe[4] = rng.uniform(-0.4, 0.4)
    xn[0] = xe[0] + rng.uniform(-20, 20); xn[1] = float(np.clip(xn[1] + rng.uniform(-3, 3), 0, 20)); xn[2] += rng.uniform(-1, 1)
    ul = int(rng.integers(2)) if rng.random() < 0.5 else r["ul_applied"]
    alpha = simplex_alpha_() if False else None
    if r["mode"] == "joint":
        u = rng.random()
        alpha = rng.dirichlet(np.ones(3)) if u < 0.6 else (np.insert(rng.dirichlet(np.ones(2)), rng.integers(3), 0.0) if u < 0.85 else np.eye(3)[rng.integers(3)])
    m, chk, elim = get_model(r["scenario"], r["mode"], N)
    upd = m.update(r["t0"], xe, xn, ul, alpha, r["ego_s_ref0"], r["nv_s_ref0"])
    rec = dict(k=k, N=N, tag="stress_perturbed", scenario=r["scenario"], method=r["method"], mode=r["mode"],
               initial=r["initial"], step=r["step"], N_run=r["N_run"], t0=r["t0"], x_ego=xe.tolist(), x_nv=xn.tolist(),
               ul_applied=ul, alpha=None if alpha is None else list(map(float, alpha)),
               ego_s_ref0=r["ego_s_ref0"], nv_s_ref0=r["nv_s_ref0"])
    try:
        rb = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
        rec.update(bnb_status=rb.status, bnb_solve_time=rb.solve_time_s, bnb_gap=rb.mip_gap, bnb_detail=rb.detail,
                   bnb_time=rb.solve_time_s)
        if rb.is_success():
            xb = rb.get_x_val(); v, iv, ok = chk.viol(xb)
            rec.update(bnb_cost=chk.cost(xb), bnb_viol=v, bnb_intviol=iv, bnb_check=ok, bnb_x=xb)
    except Exception as e:
        rec.update(bnb_status="EXC", bnb_detail=repr(e), bnb_solve_time=float("nan"))
    ro = own_gurobi(m.prog, elim)
    rec.update(own_status=ro["status"], own_time=ro["time"])
    if ro["x"] is not None:
        v, iv, ok = chk.viol(ro["x"]); rec.update(own_cost=chk.cost(ro["x"]), own_viol=v, own_check=ok, own_x=ro["x"])
    if N == 10:
        rg = solve(m.prog, backend="gurobipy", condense=False)
        rec.update(grb_status=rg.status, grb_solve_time=rg.solve_time_s, grb_time=rg.solve_time_s)
        if rg.is_success():
            xg = rg.get_x_val(); v, iv, ok = chk.viol(xg); rec.update(grb_cost=chk.cost(xg), grb_viol=v)
    else:
        rec["grb_status"] = "not_run"
    results.append(rec)
    if k % 100 == 0: print(k, f"{time.time()-t_start:.0f}s", flush=True)
pickle.dump(results, open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "results_stress.pkl"), "wb"))
print("done", len(results))
