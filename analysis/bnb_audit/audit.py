"""Audit: bnb vs gurobipy (seam + own independent model) vs SCIP on closed-loop MIQP instances.

Usage: python analysis/bnb_audit/audit.py [--quick]
Inputs: $BNB_AUDIT_DIR/instances.pkl (default results/bnb_audit) from collect.py.  Outputs: results.pkl, summary.json.
"""
import os
import sys, time, pickle, json, math
import numpy as np
import scipy.sparse as sp
from pydrake.symbolic import Variable
from aimpc_drake.params import load_scenario
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
import gurobipy as gp
from gurobipy import GRB

QUICK = "--quick" in sys.argv
rng = np.random.default_rng(7)
ENV = gp.Env(empty=True); ENV.setParam("OutputFlag", 0); ENV.start()

# --------------------------------------------------------------------------- prog -> matrices
def prog_matrices(prog):
    """Independent of aimpc_drake.solvers.extract: read bindings directly."""
    dv = prog.decision_variables()
    n = len(dv)
    isbin = np.array([v.get_type() == Variable.Type.BINARY for v in dv])
    xl, xu = np.full(n, -np.inf), np.full(n, np.inf)
    rows, lo, hi, iseq = [], [], [], []
    for b in prog.GetAllConstraints():
        e = b.evaluator()
        idx = np.asarray(prog.FindDecisionVariableIndices(b.variables()))
        A = e.GetDenseA(); l = e.lower_bound(); u = e.upper_bound()
        name = type(e).__name__
        if name == "BoundingBoxConstraint":
            for j, i in enumerate(idx):
                xl[i] = max(xl[i], l[j]); xu[i] = min(xu[i], u[j])
            continue
        for r in range(A.shape[0]):
            row = np.zeros(n); np.add.at(row, idx, A[r])
            rows.append(row); lo.append(l[r]); hi.append(u[r])
            iseq.append(name == "LinearEqualityConstraint")
    P = np.zeros((n, n)); q = np.zeros(n); c = 0.0
    for b in prog.GetAllCosts():
        e = b.evaluator(); idx = np.asarray(prog.FindDecisionVariableIndices(b.variables()))
        nm = type(e).__name__
        if nm == "QuadraticCost":
            P[np.ix_(idx, idx)] += e.Q(); np.add.at(q, idx, e.b()); c += e.c()
        elif nm == "LinearCost":
            np.add.at(q, idx, e.a()); c += e.b()
        else:
            raise ValueError(nm)
    xl[isbin] = np.maximum(xl[isbin], 0); xu[isbin] = np.minimum(xu[isbin], 1)
    return dict(n=n, isbin=isbin, xl=xl, xu=xu, A=np.array(rows), lo=np.array(lo), hi=np.array(hi),
                iseq=np.array(iseq), P=P, q=q, c=c)


def own_gurobi(prog, elim_idx, time_limit=60.0):
    """Own gurobipy model: fixed variables and `elim_idx` (eliminated through equality rows)
    substituted, so that it fits the size-limited licence.  MIPGap 0, tight tolerances."""
    d = prog_matrices(prog)
    n, A, lo, hi = d["n"], d["A"], d["lo"], d["hi"]
    fixed = np.isfinite(d["xl"]) & (d["xl"] == d["xu"])
    D = np.array([i for i in elim_idx if not fixed[i]], dtype=int)
    K = np.array([i for i in range(n) if not fixed[i] and i not in set(D)], dtype=int)
    # equality rows involving D
    R = np.flatnonzero(d["iseq"] & (np.abs(A[:, D]).sum(1) > 0)) if D.size else np.zeros(0, int)
    assert R.size == D.size, (R.size, D.size)
    # x = T y + t, y = x[K]
    T = np.zeros((n, K.size)); t = np.zeros(n)
    T[K, np.arange(K.size)] = 1.0
    t[fixed] = d["xl"][fixed]
    if D.size:
        ARD = A[np.ix_(R, D)]
        inv = np.linalg.inv(ARD)
        rest = np.setdiff1d(np.arange(n), D)
        # A_RD x_D = lo_R - A_R,rest x_rest
        Arest = A[np.ix_(R, rest)]
        T[D] = -inv @ (Arest @ T[rest]); t[D] = inv @ (lo[R] - Arest @ t[rest])
    keep_rows = np.setdiff1d(np.arange(A.shape[0]), R)
    Ay = A[keep_rows] @ T; off = A[keep_rows] @ t
    # bounds of eliminated vars become rows
    extra = [(T[i], d["xl"][i] - t[i], d["xu"][i] - t[i]) for i in D
             if np.isfinite(d["xl"][i]) or np.isfinite(d["xu"][i])]
    m = gp.Model(env=ENV)
    try:
        vt = np.where(d["isbin"][K], GRB.BINARY, GRB.CONTINUOUS)
        y = m.addMVar(K.size, lb=d["xl"][K], ub=d["xu"][K], vtype=vt)
        L = lo[keep_rows] - off; U = hi[keep_rows] - off
        Ay_all = np.vstack([Ay] + [e[0][None] for e in extra]) if extra else Ay
        L = np.concatenate([L, [e[1] for e in extra]]); U = np.concatenate([U, [e[2] for e in extra]])
        nz = np.abs(Ay_all).sum(1) > 0
        assert np.all((L[~nz] <= 1e-9) & (U[~nz] >= -1e-9))
        Ay_all, L, U = Ay_all[nz], L[nz], U[nz]
        fl, fu = np.isfinite(L), np.isfinite(U)
        eq = fl & fu & (np.abs(U - L) <= 0)
        for mask, sense, rhs in ((eq, "=", L), (fu & ~eq, "<", U), (fl & ~eq, ">", L)):
            if mask.any():
                m.addMConstr(sp.csr_matrix(Ay_all[mask]), y, sense, rhs[mask])
        P, q, c = d["P"], d["q"], d["c"]
        Py = T.T @ P @ T; qy = T.T @ (P @ t + q); cy = 0.5 * t @ P @ t + q @ t + c
        Py = 0.5 * (Py + Py.T)
        m.setMObjective(sp.csr_matrix(0.5 * Py), qy, float(cy), xQ_L=y, xQ_R=y, sense=GRB.MINIMIZE)
        m.Params.MIPGap = 0.0; m.Params.MIPGapAbs = 1e-9
        m.Params.FeasibilityTol = 1e-9; m.Params.IntFeasTol = 1e-9; m.Params.OptimalityTol = 1e-9
        m.Params.TimeLimit = time_limit
        t0 = time.perf_counter(); m.optimize(); dt = time.perf_counter() - t0
        st = m.Status
        if st == GRB.INF_OR_UNBD:
            m.Params.DualReductions = 0; m.optimize(); st = m.Status
        if m.SolCount == 0:
            return dict(status={GRB.INFEASIBLE: "infeasible"}.get(st, f"grb{st}"), x=None, cost=math.inf,
                        time=dt, nvar=K.size, bound=None)
        yv = np.array(y.X); yv[d["isbin"][K]] = np.round(yv[d["isbin"][K]])
        x = T @ yv + t
        return dict(status="optimal" if st == GRB.OPTIMAL else f"grb{st}", x=x, cost=None, time=dt,
                    nvar=K.size, bound=float(m.ObjBound))
    finally:
        m.dispose()

# --------------------------------------------------------------------------- checks
class Checker:
    def __init__(self, prog):
        self.prog = prog
        self.cons = prog.GetAllConstraints(); self.costs = prog.GetAllCosts()
        self.idx = [np.asarray(prog.FindDecisionVariableIndices(b.variables())) for b in self.cons]
        dv = prog.decision_variables()
        self.bin = np.array([i for i, v in enumerate(dv) if v.get_type() == Variable.Type.BINARY])

    def viol(self, x):
        worst = 0.0
        for b, idx in zip(self.cons, self.idx):
            e = b.evaluator(); val = e.Eval(x[idx])
            l, u = e.lower_bound(), e.upper_bound()
            v = np.max(np.maximum(np.maximum(l - val, val - u), 0.0)) if val.size else 0.0
            worst = max(worst, float(v))
        intv = float(np.max(np.abs(x[self.bin] - np.round(x[self.bin])))) if self.bin.size else 0.0
        return worst, intv, bool(self.prog.CheckSatisfied(self.cons, x, 1e-6))

    def cost(self, x):
        return float(np.sum(self.prog.EvalBindings(self.costs, x)))

# --------------------------------------------------------------------------- instances
inst_all = pickle.load(open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "instances.pkl"), "rb"))
def simplex_alpha():
    u = rng.random()
    if u < 0.6: return rng.dirichlet(np.ones(3))
    a = rng.dirichlet(np.ones(2)); z = rng.integers(3)
    if u < 0.85:
        out = np.insert(a, z, 0.0); return out
    out = np.zeros(3); out[z] = 1.0; return out

jobs = []  # (N, instance dict, tag)
n15 = [r for r in inst_all if r["N_run"] == 15]
n10 = [r for r in inst_all if r["N_run"] == 10]
if QUICK:
    n15 = [n15[i] for i in rng.choice(len(n15), 60, replace=False)]
    n10 = [n10[i] for i in rng.choice(len(n10), 20, replace=False)]
for r in n15:
    jobs.append((15, r, "closed_loop"))
joint15 = [r for r in n15 if r["mode"] == "joint"]
for i in rng.choice(len(joint15), min(len(joint15), 40 if QUICK else 500), replace=False):
    r = dict(joint15[i]); r["alpha"] = simplex_alpha(); jobs.append((15, r, "random_alpha"))
for r in n10:
    jobs.append((10, r, "closed_loop_N10run"))
for i in rng.choice(len(n15), 20 if QUICK else 300, replace=False):
    jobs.append((10, n15[i], "closed_loop_N15states"))
joint10 = [r for r in n10 if r["mode"] == "joint"]
for i in rng.choice(len(joint10), min(len(joint10), 10 if QUICK else 150), replace=False):
    r = dict(joint10[i]); r["alpha"] = simplex_alpha(); jobs.append((10, r, "random_alpha"))
scip_pick = set(rng.choice(len(jobs), 10 if QUICK else 40, replace=False).tolist())
# make sure SCIP sees both horizons and every mode
for N in (15, 10):
    for mode in ("joint", "cv", "ca"):
        c = [k for k, (NN, r, tag) in enumerate(jobs) if NN == N and r["mode"] == mode]
        scip_pick.update(rng.choice(c, min(len(c), 2 if QUICK else 5), replace=False).tolist())
# the seam's gurobipy (condensed at N = 15: ~1 s per joint instance) on a subset; own gurobipy on all
c15 = [k for k, (NN, r, tag) in enumerate(jobs) if NN == 15 and tag == "closed_loop"]
a15 = [k for k, (NN, r, tag) in enumerate(jobs) if NN == 15 and tag == "random_alpha"]
seam_pick = set(rng.choice(c15, min(len(c15), 30 if QUICK else 450), replace=False).tolist())
seam_pick |= set(rng.choice(a15, min(len(a15), 10 if QUICK else 150), replace=False).tolist())
seam_pick |= {k for k, (NN, r, tag) in enumerate(jobs) if NN == 10}
seam_pick |= scip_pick
print("jobs", len(jobs), "scip", len(scip_pick), "seam gurobipy", len(seam_pick), flush=True)

models = {}
def get_model(scen, mode, N):
    key = (scen, mode, N)
    if key not in models:
        sc = load_scenario(scen).replace(ego_mpc={"N": N})
        m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, mode)
        sl = m._slices
        xe = np.arange(sl["xe"].start, sl["xe"].stop).reshape(5, N + 1)  # column-major blocks
        elim = np.concatenate([xe[3, 1:], xe[4, 1:]])  # ego lateral states l, r_l at k = 1..N
        models[key] = (m, Checker(m.prog), elim)
    return models[key]

def rel(a, b):
    return abs(a - b) / max(1.0, abs(b))

results = []
t_start = time.time()
for k, (N, r, tag) in enumerate(jobs):
    m, chk, elim = get_model(r["scenario"], r["mode"], N)
    upd = m.update(r["t0"], r["x_ego"], r["x_nv"], r["ul_applied"], r["alpha"], r["ego_s_ref0"], r["nv_s_ref0"])
    rec = dict(k=k, N=N, tag=tag, scenario=r["scenario"], method=r["method"], mode=r["mode"],
               initial=r["initial"], step=r["step"], N_run=r["N_run"], t0=r["t0"],
               x_ego=r["x_ego"].tolist(), x_nv=r["x_nv"].tolist(), ul_applied=r["ul_applied"],
               alpha=None if r["alpha"] is None else np.asarray(r["alpha"]).tolist(),
               ego_s_ref0=r["ego_s_ref0"], nv_s_ref0=r["nv_s_ref0"])
    # bnb
    try:
        t0 = time.perf_counter(); rb = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd)); tb = time.perf_counter() - t0
        xb = rb.get_x_val() if rb.is_success() else None
        rec.update(bnb_status=rb.status, bnb_time=tb, bnb_solve_time=rb.solve_time_s, bnb_gap=rb.mip_gap,
                   bnb_bound=rb.bound, bnb_nodes=rb.nodes, bnb_detail=rb.detail,
                   bnb_cost_rep=rb.get_optimal_cost())
    except Exception as e:
        xb = None; rec.update(bnb_status="EXC", bnb_detail=repr(e), bnb_time=float("nan"))
    if xb is not None:
        v, iv, ok = chk.viol(xb)
        rec.update(bnb_cost=chk.cost(xb), bnb_viol=v, bnb_intviol=iv, bnb_check=ok, bnb_x=xb)
    # gurobipy seam
    kw = dict(condense=False) if N == 10 else {}
    if k in seam_pick:
        t0 = time.perf_counter(); rg = solve(m.prog, backend="gurobipy", **kw); tg = time.perf_counter() - t0
        rec.update(grb_status=rg.status, grb_time=tg, grb_solve_time=rg.solve_time_s, grb_detail=rg.detail,
                   grb_gap=rg.mip_gap)
    else:
        rg = None; rec.update(grb_status="not_run")
    if rg is not None and rg.is_success():
        xg = rg.get_x_val(); v, iv, ok = chk.viol(xg)
        rec.update(grb_cost=chk.cost(xg), grb_viol=v, grb_intviol=iv, grb_check=ok, grb_x=xg)
    # own independent gurobipy
    ro = own_gurobi(m.prog, elim)
    rec.update(own_status=ro["status"], own_time=ro["time"], own_nvar=ro["nvar"], own_bound=ro["bound"])
    if ro["x"] is not None:
        v, iv, ok = chk.viol(ro["x"])
        rec.update(own_cost=chk.cost(ro["x"]), own_viol=v, own_intviol=iv, own_check=ok, own_x=ro["x"])
    if k in scip_pick:
        t0 = time.perf_counter(); rs = solve(m.prog, backend="scip", time_limit_s=120); ts = time.perf_counter() - t0
        rec.update(scip_status=rs.status, scip_time=ts)
        if rs.is_success():
            xs = rs.get_x_val(); v, iv, ok = chk.viol(xs)
            rec.update(scip_cost=chk.cost(xs), scip_viol=v, scip_check=ok)
    results.append(rec)
    if k % 100 == 0:
        print(k, f"{time.time() - t_start:.0f}s", rec["bnb_status"], rec.get("bnb_cost"), rec["grb_status"],
              rec.get("grb_cost"), rec["own_status"], rec.get("own_cost"), flush=True)
pickle.dump(results, open(os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "results%s.pkl") % ("_quick" if QUICK else ""), "wb"))
print("done", len(results), f"{time.time() - t_start:.0f}s")
