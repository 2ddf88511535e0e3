"""Backend ``scip``: pyscipopt (optional); the quadratic objective is split into small
epigraphs, one per eigen-direction of each connected block of the Hessian."""

from __future__ import annotations

import numpy as np

from .backend_base import Backend, BackendOutput
from .bnb import REL_GAP
from .extract import MiqpData


def solve_scip(data: MiqpData, time_limit_s, x0, prio, node_limit):
    import pyscipopt as ps
    from scipy.sparse.csgraph import connected_components
    m = ps.Model()
    m.hideOutput()
    n = data.n
    isb = np.zeros(n, dtype=bool)
    isb[data.binary] = True
    xs = []
    for j in range(n):
        lb = None if not np.isfinite(data.xl[j]) else float(data.xl[j])
        ub = None if not np.isfinite(data.xu[j]) else float(data.xu[j])
        xs.append(m.addVar(name=f"x{j}", vtype="B" if isb[j] else "C", lb=lb, ub=ub))
    A = data.A.tocsr()
    for i in range(data.m):
        s, e = A.indptr[i], A.indptr[i + 1]
        if (s == e and data.l[i] <= 0 <= data.u[i]) or (
                not np.isfinite(data.l[i]) and not np.isfinite(data.u[i])):
            continue
        expr = ps.quicksum(float(v) * xs[k] for k, v in zip(A.indices[s:e], A.data[s:e]))
        lhs = None if not np.isfinite(data.l[i]) else float(data.l[i])
        rhs = None if not np.isfinite(data.u[i]) else float(data.u[i])
        m.addCons(_ranged(expr, lhs, rhs))
    # epigraphs of the quadratic objective, per connected block and eigenvector
    P = data.P.tocsr()
    obj_terms = []
    epi = []  # (t, w, coeff vector idx, vals)
    if P.nnz:
        ncomp, lab = connected_components(P != 0, directed=False)
        Pd = P.toarray()
        for cidx in range(ncomp):
            idx = np.flatnonzero(lab == cidx)
            blk = Pd[np.ix_(idx, idx)]
            if not np.any(blk):
                continue
            w_, V = np.linalg.eigh(blk)
            wmax = max(1e-300, float(np.max(np.abs(w_))))
            for k in range(w_.size):
                if w_[k] <= 1e-12 * wmax:
                    continue
                v = V[:, k] * np.sqrt(w_[k])
                nz = np.abs(v) > 1e-14 * np.abs(v).max()
                ii, vv = idx[nz], v[nz]
                t = m.addVar(lb=0.0, ub=None, name=f"t{len(epi)}")
                if ii.size == 1:
                    m.addCons(t >= float(vv[0]) ** 2 * xs[ii[0]] * xs[ii[0]])
                else:
                    w = m.addVar(lb=None, ub=None, name=f"w{len(epi)}")
                    m.addCons(w == ps.quicksum(float(a) * xs[k2] for k2, a in zip(ii, vv)))
                    m.addCons(t >= w * w)
                    epi.append((t, w, ii, vv))
                    obj_terms.append(0.5 * t)
                    continue
                epi.append((t, None, ii, vv))
                obj_terms.append(0.5 * t)
    lin = ps.quicksum(float(data.q[j]) * xs[j] for j in range(n) if data.q[j] != 0.0)
    m.setObjective(lin + ps.quicksum(obj_terms) + float(data.c), "minimize")
    m.setParam("limits/gap", REL_GAP)
    m.setParam("numerics/feastol", 1e-7)
    if time_limit_s is not None:
        m.setParam("limits/time", max(1e-3, float(time_limit_s)))
    if node_limit is not None:
        m.setParam("limits/nodes", int(node_limit))
    if prio is not None:
        for j in data.binary:
            m.chgVarBranchPriority(xs[j], int(prio[j]))
    if x0 is not None:
        # A MIP start in the problem stage must be a *partial* solution (createSol + trySol
        # fails there with "cannot call method <SCIPtrySolFree> in problem creation stage").
        sol = m.createPartialSol()
        xx = np.array(x0, dtype=float)
        xx[data.binary] = np.round(xx[data.binary])
        for j in range(n):
            m.setSolVal(sol, xs[j], float(xx[j]))
        for t, w, ii, vv in epi:
            val = float(vv @ xx[ii])
            if w is not None:
                m.setSolVal(sol, w, val)
            m.setSolVal(sol, t, val * val)
        try:
            m.addSol(sol)
        except Exception:  # a rejected start is not an error: SCIP simply starts without it
            pass
    m.optimize()
    st = m.getStatus()
    has = m.getNSols() > 0
    xv = None
    cost = float("inf")
    if has:
        best = m.getBestSol()
        xv = np.array([m.getSolVal(best, v) for v in xs])
        xv[data.binary] = np.round(xv[data.binary])
        cost = data.objective(xv)
    nodes = int(m.getNNodes())
    bound = float(m.getDualbound()) if has else -float("inf")
    mapping = {"optimal": "optimal", "gaplimit": "optimal", "infeasible": "infeasible",
               "unbounded": "unbounded", "inforunbd": "infeasible"}
    if st in mapping:
        status = mapping[st]
    elif st == "timelimit":
        status = "time_limit_incumbent" if has else "time_limit_no_incumbent"
    elif st in ("nodelimit", "totalnodelimit", "stallnodelimit"):
        status = "node_limit_incumbent" if has else "node_limit_no_incumbent"
    else:
        status = "time_limit_incumbent" if has else "error"
    return xv, cost, status, nodes, bound, f"scip status {st}"


def _ranged(expr, lhs, rhs):
    from pyscipopt.scip import ExprCons
    return ExprCons(expr, lhs=lhs, rhs=rhs)


class ScipBackend(Backend):
    name = "scip"

    def probe(self):
        try:
            import pyscipopt  # noqa: F401  (optional)
        except Exception as e:  # noqa: BLE001 - ImportError and broken installs
            return False, f"{type(e).__name__}: {e}"
        return True, ""

    def solve(self, req):
        return BackendOutput(*solve_scip(req.data, req.time_limit_s, req.x0,
                                         req.branch_priority, req.node_limit))
