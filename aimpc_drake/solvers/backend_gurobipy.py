"""Backend ``gurobipy``: the matrix form translated to gurobipy.

The pip licence is size-limited (a model with a quadratic objective may have at most 200
variables); when the full model is refused (error 10010) or known not to fit, the *condensed*
formulation (:mod:`aimpc_drake.solvers.condense`) is solved instead.  ``detail`` says which form
was used.  gurobipy is optional: it is imported on the first probe.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .backend_base import Backend, BackendOutput, ModelTooLarge
from .bnb import REL_GAP
from .condense import condense
from .extract import MiqpData

#: One gurobipy Env per process and the licence's size limit (a probe, not history).
_GRB: dict = {}


def gurobi_info():
    """Import gurobipy, start one quiet Env and probe the licence size limit."""
    if _GRB:
        return _GRB
    try:
        import gurobipy as gp
        env = gp.Env(empty=True)
        env.setParam("OutputFlag", 0)
        env.start()
        limit = None
        m = gp.Model(env=env)
        x = m.addMVar(201)
        m.setMObjective(sp.identity(201, format="csr"), None, 0.0, xQ_L=x, xQ_R=x)
        try:
            m.optimize()
        except gp.GurobiError as e:
            if e.errno == 10010:
                limit = 200
            else:
                raise
        finally:
            m.dispose()
        _GRB.update(ok=True, why="", env=env, gp=gp, qp_var_limit=limit)
    except Exception as e:
        _GRB.update(ok=False, why=f"gurobipy unusable: {type(e).__name__}: {e}")
    return _GRB


def _grb_solve_data(data: MiqpData, time_limit_s, x0, prio, node_limit):
    info = gurobi_info()
    gp = info["gp"]
    GRB = gp.GRB
    m = gp.Model(env=info["env"])
    try:
        vt = np.full(data.n, GRB.CONTINUOUS)
        vt[data.binary] = GRB.BINARY
        x = m.addMVar(data.n, lb=data.xl, ub=data.xu, vtype=vt)
        if data.m:
            A = data.A.tocsr()
            eq = np.isfinite(data.l) & (data.l == data.u)
            up = np.isfinite(data.u) & ~eq
            lo = np.isfinite(data.l) & ~eq
            for mask, sense, rhs in ((eq, "=", data.l), (up, "<", data.u), (lo, ">", data.l)):
                if mask.any():
                    m.addMConstr(A[mask], x, sense, rhs[mask])
        if data.P.nnz:
            m.setMObjective(0.5 * data.P.tocsr(), data.q, data.c, xQ_L=x, xQ_R=x,
                            sense=GRB.MINIMIZE)
        else:
            m.setMObjective(None, data.q, data.c, xc=x, sense=GRB.MINIMIZE)
        m.Params.MIPGap = REL_GAP
        m.Params.FeasibilityTol = 1e-7
        m.Params.IntFeasTol = 1e-7
        if time_limit_s is not None:
            m.Params.TimeLimit = max(0.0, float(time_limit_s))
        if node_limit is not None:
            m.Params.NodeLimit = float(node_limit)
        if x0 is not None:
            x.Start = x0
        if prio is not None and data.binary.size:
            pr = np.zeros(data.n, dtype=int)
            pr[data.binary] = np.asarray(prio, dtype=float)[data.binary].astype(int)
            x.BranchPriority = pr
        try:
            m.optimize()
        except gp.GurobiError as e:
            if e.errno == 10010:
                raise ModelTooLarge(str(e))
            raise
        st = m.Status
        if st == GRB.INF_OR_UNBD:
            m.Params.DualReductions = 0
            m.optimize()
            st = m.Status
        nodes = int(m.NodeCount) if m.IsMIP else 0
        has = m.SolCount > 0
        xv = np.array(x.X) if has else None
        cost = float(m.ObjVal) if has else float("inf")
        bound = float(m.ObjBound) if (m.IsMIP and has) else (cost if has else -float("inf"))
        if st == GRB.OPTIMAL:
            status = "optimal"
        elif st == GRB.TIME_LIMIT:
            status = "time_limit_incumbent" if has else "time_limit_no_incumbent"
        elif st == GRB.NODE_LIMIT:
            status = "node_limit_incumbent" if has else "node_limit_no_incumbent"
        elif st == GRB.INFEASIBLE:
            status = "infeasible"
        elif st == GRB.UNBOUNDED:
            status = "unbounded"
        elif has:
            status = "time_limit_incumbent"
        else:
            status = "error"
        return xv, cost, status, nodes, bound, f"gurobi status {st}"
    finally:
        m.dispose()


def solve_gurobipy(data, time_limit_s, x0, prio, node_limit, condense_mode=None):
    info = gurobi_info()
    lim = info.get("qp_var_limit")
    want_condensed = condense_mode is True
    if condense_mode is None and lim is not None and data.P.nnz and data.n > lim:
        want_condensed = True
    note = ""
    if not want_condensed:
        try:
            out = _grb_solve_data(data, time_limit_s, x0, prio, node_limit)
            return out[:5] + (out[5] + "; full formulation",)
        except ModelTooLarge as e:
            if condense_mode is False:
                raise
            info["qp_var_limit"] = min(lim or data.n - 1, data.n - 1)
            note = f"full model refused ({e}); "
    sc = data.meta["structure"].solver_cache if "structure" in data.meta else {}
    cd = condense(data, pivots=sc.get("condense_pivots"))
    sc["condense_pivots"] = cd.pivots
    z0 = cd.reduce(x0) if x0 is not None else None
    zp = np.asarray(prio)[cd.keep] if prio is not None else None
    t0 = time.perf_counter()
    out = _grb_solve_data(cd.data, None if time_limit_s is None else time_limit_s,
                          z0, zp, node_limit)
    z, cost, status, nodes, bound, det = out
    x = cd.recover(z) if z is not None else None
    if x is not None:
        x[data.binary] = np.round(x[data.binary])
        cost = data.objective(x)
    return (x, cost, status, nodes, bound,
            note + det + f"; condensed formulation ({cd.data.n} of {data.n} variables, "
            f"{cd.eliminated.size} eliminated, {1e3 * (time.perf_counter() - t0):.1f} ms)")


class GurobipyBackend(Backend):
    name = "gurobipy"

    def probe(self):
        info = gurobi_info()
        return info["ok"], info["why"]

    def solve(self, req):
        return BackendOutput(*solve_gurobipy(req.data, req.time_limit_s, req.x0,
                                             req.branch_priority, req.node_limit,
                                             req.condense))
