import os
import pickle, numpy as np, sys
src = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "audit.py")).read().split("# --------------------------------------------------------------------------- instances")[0]
exec(src)
R = pickle.load(open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "results.pkl"), "rb"))
K = int(sys.argv[1])
r = [x for x in R if x["k"] == K][0]
N = r["N"]
sc = load_scenario(r["scenario"]).replace(ego_mpc={"N": N})
m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, r["mode"])
m.update(r["t0"], np.array(r["x_ego"]), np.array(r["x_nv"]), r["ul_applied"], None if r["alpha"] is None else np.array(r["alpha"]), r["ego_s_ref0"], r["nv_s_ref0"])
d = prog_matrices(m.prog)
xb, xo = r["bnb_x"], r["own_x"]
n = d["n"]; print("n", n)
def build(fixbin=None, start=None, presolve=None):
    g = gp.Model(env=ENV)
    vt = np.where(d["isbin"], GRB.BINARY, GRB.CONTINUOUS)
    xl, xu = d["xl"].copy(), d["xu"].copy()
    if fixbin is not None:
        xl[d["isbin"]] = xu[d["isbin"]] = fixbin[d["isbin"]]
    x = g.addMVar(n, lb=xl, ub=xu, vtype=vt)
    A, lo, hi = d["A"], d["lo"], d["hi"]
    fl, fu = np.isfinite(lo), np.isfinite(hi); eq = fl & fu & (lo == hi)
    for mask, sense, rhs in ((eq, "=", lo), (fu & ~eq, "<", hi), (fl & ~eq, ">", lo)):
        if mask.any(): g.addMConstr(sp.csr_matrix(A[mask]), x, sense, rhs[mask])
    g.setMObjective(sp.csr_matrix(0.5 * d["P"]), d["q"], d["c"], xQ_L=x, xQ_R=x, sense=GRB.MINIMIZE)
    g.Params.MIPGap = 0; g.Params.FeasibilityTol = 1e-9; g.Params.IntFeasTol = 1e-9
    if presolve is not None: g.Params.Presolve = presolve
    if start is not None: x.Start = start
    g.optimize()
    return g, x
for label, kw in (("free", {}), ("fix bnb binaries", dict(fixbin=xb)), ("fix own binaries", dict(fixbin=xo)),
                  ("start=bnb", dict(start=xb)), ("presolve off", dict(presolve=0))):
    g, x = build(**kw)
    print(label, "status", g.Status, "obj", g.ObjVal if g.SolCount else None, "nodes", g.NodeCount if g.IsMIP else 0)
    g.dispose()
