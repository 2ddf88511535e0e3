"""The Gurobi-side mismatches all have alpha with ~1e-13 entries: clean them (set < 1e-9 to 0)
and re-solve with bnb, seam gurobipy and own gurobipy (default presolve)."""
import os
import json, numpy as np
src = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "audit.py")).read().split("# --------------------------------------------------------------------------- instances")[0]
exec(src)
S = json.load(open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "summary_main.json")))
def rel(a, b): return (a - b) / max(1.0, abs(b))
for mm in S["mismatches"]:
    if mm["mode"] != "joint": continue
    N = mm["N"]
    sc = load_scenario(mm["scenario"]).replace(ego_mpc={"N": N})
    m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, "joint")
    chk = Checker(m.prog)
    xe = np.arange(m._slices["xe"].start, m._slices["xe"].stop).reshape(5, N + 1)
    elim = np.concatenate([xe[3, 1:], xe[4, 1:]])
    row = [mm["k"], N]
    for clean in (False, True):
        a = np.array(mm["alpha"]); 
        if clean: a[a < 1e-9] = 0.0
        upd = m.update(mm["t0"], np.array(mm["x_ego"]), np.array(mm["x_nv"]), mm["ul_applied"], a, mm["ego_s_ref0"], mm["nv_s_ref0"])
        rb = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd)); cb = chk.cost(rb.get_x_val())
        rg = solve(m.prog, backend="gurobipy", **(dict(condense=False) if N == 10 else {})); cg = chk.cost(rg.get_x_val())
        o = own_gurobi(m.prog, elim); co = chk.cost(o["x"])
        row += [("clean" if clean else "raw"), round(cb, 6), round(cg, 6), round(co, 6)]
    print(*row)
