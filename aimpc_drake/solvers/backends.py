"""Backends and the :func:`solve` entry point.

Backends (:data:`BACKENDS`):

``bnb``
    Our exact branch-and-bound: on the joint merge MIQP, when the caller passes it
    (``structured=``), the structured search of :mod:`aimpc_drake.solvers.merge_bnb` (DAQP node
    QPs, OSQP optional); otherwise the generic
    tree over OSQP (:mod:`aimpc_drake.solvers.bnb`).
``gurobipy``
    The matrix form translated to gurobipy.  The pip licence is size-limited
    (a model with a quadratic objective may have at most 200 variables); when
    the full model is refused (error 10010) or known not to fit, the
    *condensed* formulation (:mod:`aimpc_drake.solvers.condense`) is solved
    instead.  ``detail`` says which form was used.
``scip``
    pyscipopt; the quadratic objective is split into small epigraphs, one per
    eigen-direction of each connected block of the Hessian.
``drake-gurobi``, ``drake-mosek``
    Drake's own solvers, when ``available()`` and ``enabled()``.
``drake-bnb``
    pydrake's ``MixedIntegerBranchAndBound`` over Clarabel (reference only).

``auto`` tries drake-gurobi, drake-mosek, gurobipy (if it imports, its
licence works and the model fits, possibly condensed), then bnb.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .extract import MiqpData, check_supported, extract, get_structure
from .result import MiqpResult
from .bnb import solve_bnb_data, REL_GAP, FEAS_TOL
from .condense import condense

__all__ = ["solve", "available_backends", "BACKENDS", "BackendUnavailableError",
           "solve_data", "Backend", "BackendOutput", "SolveRequest", "BACKEND_OBJECTS"]

#: All backend names.
BACKENDS = ("bnb", "gurobipy", "scip", "drake-gurobi", "drake-mosek", "drake-bnb")


class BackendUnavailableError(ValueError):
    """A backend was requested explicitly but cannot be used."""


class _TooLarge(Exception):
    """gurobipy's licence refuses the model even in condensed form."""


_AVAIL: dict = {}


def _probe(name):
    if name in _AVAIL:
        return _AVAIL[name]
    ok, why = False, ""
    try:
        if name == "bnb":
            import osqp  # noqa: F401
            ok = True
        elif name == "gurobipy":
            info = _gurobi_info()
            ok, why = info["ok"], info["why"]
        elif name == "scip":
            import pyscipopt  # noqa: F401
            ok = True
        elif name in ("drake-gurobi", "drake-mosek"):
            from pydrake.solvers import GurobiSolver, MosekSolver
            cls = GurobiSolver if name == "drake-gurobi" else MosekSolver
            if not cls().available():
                why = f"{cls.__name__} not compiled into this Drake build"
            elif not cls().enabled():
                why = f"{cls.__name__} not enabled (licence missing)"
            else:
                ok = True
        elif name == "drake-bnb":
            from pydrake.solvers import MixedIntegerBranchAndBound, ClarabelSolver  # noqa
            ok = ClarabelSolver().available() and ClarabelSolver().enabled()
            why = "" if ok else "ClarabelSolver not available"
    except Exception as e:  # ImportError and licence errors
        ok, why = False, f"{type(e).__name__}: {e}"
    _AVAIL[name] = (ok, why)
    return ok, why


def available_backends():
    """Names of the backends usable right now (probed lazily, cached).

    Returns
    -------
    list of str
    """
    return [b for b in BACKENDS if _probe(b)[0]]


# ----------------------------------------------------------------------------- gurobipy
_GRB: dict = {}


def _gurobi_info():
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
    info = _gurobi_info()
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
                raise _TooLarge(str(e))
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


def _solve_gurobipy(data, time_limit_s, x0, prio, node_limit, condense_mode=None):
    info = _gurobi_info()
    lim = info.get("qp_var_limit")
    want_condensed = condense_mode is True
    if condense_mode is None and lim is not None and data.P.nnz and data.n > lim:
        want_condensed = True
    note = ""
    if not want_condensed:
        try:
            out = _grb_solve_data(data, time_limit_s, x0, prio, node_limit)
            return out[:5] + (out[5] + "; full formulation",)
        except _TooLarge as e:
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


# ----------------------------------------------------------------------------- SCIP
def _solve_scip(data: MiqpData, time_limit_s, x0, prio, node_limit):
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


# ----------------------------------------------------------------------------- Drake
def _solve_drake(prog, name, time_limit_s, x0, node_limit):
    from pydrake.solvers import GurobiSolver, MosekSolver, SolverOptions, SolutionResult
    solver = GurobiSolver() if name == "drake-gurobi" else MosekSolver()
    opts = SolverOptions()
    sid = solver.solver_id()
    if name == "drake-gurobi":
        opts.SetOption(sid, "MIPGap", REL_GAP)
        if time_limit_s is not None:
            opts.SetOption(sid, "TimeLimit", float(time_limit_s))
        if node_limit is not None:
            opts.SetOption(sid, "NodeLimit", float(node_limit))
    else:
        opts.SetOption(sid, "MSK_DPAR_MIO_TOL_REL_GAP", REL_GAP)
        if time_limit_s is not None:
            opts.SetOption(sid, "MSK_DPAR_MIO_MAX_TIME", float(time_limit_s))
        if node_limit is not None:
            opts.SetOption(sid, "MSK_IPAR_MIO_MAX_NUM_RELAXS", int(node_limit))
    r = solver.Solve(prog, None if x0 is None else np.asarray(x0), opts)
    sr = r.get_solution_result()
    x = np.asarray(r.get_x_val(), dtype=float)
    has = x.size == prog.num_vars() and np.all(np.isfinite(x))
    if sr == SolutionResult.kSolutionFound:
        status = "optimal"
    elif sr == SolutionResult.kIterationLimit:
        status = "time_limit_incumbent" if has else "time_limit_no_incumbent"
    elif sr == SolutionResult.kInfeasibleConstraints:
        status = "infeasible"
    elif sr in (SolutionResult.kUnbounded, SolutionResult.kDualInfeasible):
        status = "unbounded"
    else:
        status = "error"
    cost = float(r.get_optimal_cost()) if status.endswith("incumbent") or status == "optimal" \
        else float("inf")
    return (x if has else None), cost, status, 0, -float("inf"), f"drake {sr}"


def _solve_drake_bnb(prog, node_limit):
    from pydrake.solvers import (MixedIntegerBranchAndBound, ClarabelSolver,
                                 SolutionResult)
    opts = MixedIntegerBranchAndBound.Options()
    if node_limit is not None:
        opts.max_explored_nodes = int(node_limit)
    bnb = MixedIntegerBranchAndBound(prog, ClarabelSolver().solver_id(), opts)
    sr = bnb.Solve()
    if sr == SolutionResult.kSolutionFound:
        x = np.asarray(bnb.GetSolution(prog.decision_variables()), dtype=float).reshape(-1)
        return x, float(bnb.GetOptimalCost()), "optimal", 0, -float("inf"), f"drake-bnb {sr}"
    if sr == SolutionResult.kInfeasibleConstraints:
        return None, float("inf"), "infeasible", 0, float("inf"), f"drake-bnb {sr}"
    if sr == SolutionResult.kUnbounded:
        return None, -float("inf"), "unbounded", 0, -float("inf"), f"drake-bnb {sr}"
    if sr == SolutionResult.kIterationLimit:  # max_explored_nodes reached
        cost = float(bnb.GetOptimalCost())
        if np.isfinite(cost):
            x = np.asarray(bnb.GetSolution(prog.decision_variables()), dtype=float).reshape(-1)
            return x, cost, "node_limit_incumbent", int(node_limit or 0), -float("inf"), \
                f"drake-bnb {sr}"
        return None, float("inf"), "node_limit_no_incumbent", int(node_limit or 0), \
            -float("inf"), f"drake-bnb {sr}"
    return None, float("inf"), "error", 0, -float("inf"), f"drake-bnb {sr}"


# ----------------------------------------------------------------------------- entry
def _require(name):
    ok, why = _probe(name)
    if not ok:
        raise BackendUnavailableError(
            f"backend {name!r} is unavailable: {why or 'not usable'}; available backends: "
            f"{available_backends()}")


def solve_data(data: MiqpData, backend="bnb", time_limit_s=None, initial_guess=None,
               branch_priority=None, node_limit=None, cache=None, condense_mode=None):
    """Solve a :class:`MiqpData` directly (no Drake program needed).

    Parameters
    ----------
    data : MiqpData
    backend : {'bnb', 'gurobipy', 'scip'}
    time_limit_s, initial_guess, branch_priority, node_limit
        As in :func:`solve`.
    cache : dict, optional
        Reuse cache for the bnb OSQP object.
    condense_mode : bool or None
        gurobipy only: force (True) / forbid (False) the condensed form.

    Returns
    -------
    tuple
        ``(x, cost, status, nodes, bound, detail)``.
    """
    if backend == "bnb":
        o = solve_bnb_data(data, time_limit_s, initial_guess, branch_priority, node_limit,
                           cache)
        return o.x, o.cost, o.status, o.nodes, o.bound, o.detail
    if backend == "gurobipy":
        _require("gurobipy")
        return _solve_gurobipy(data, time_limit_s, initial_guess, branch_priority,
                               node_limit, condense_mode)
    if backend == "scip":
        _require("scip")
        return _solve_scip(data, time_limit_s, initial_guess, branch_priority, node_limit)
    raise ValueError(f"solve_data supports bnb, gurobipy, scip; got {backend!r}")


def _checked_guess(n, initial_guess, branch_priority):
    """The initial guess as a flat array (or None); both arguments must have n entries."""
    x0 = None
    if initial_guess is not None:
        x0 = np.asarray(initial_guess, dtype=float).reshape(-1)
        if x0.size != n:
            raise ValueError(f"initial_guess must have {n} entries, got {x0.size}")
    if branch_priority is not None:
        bp = np.asarray(branch_priority).reshape(-1)
        if bp.size != n:
            raise ValueError(f"branch_priority must have {n} entries, got {bp.size}")
    return x0


def _solve_structured_first(prog, handler, time_limit_s, initial_guess, branch_priority, t0):
    """The structured handler without extraction; None if it declines."""
    check_supported(prog)
    s, _ = get_structure(prog)
    x0 = _checked_guess(s.n, initial_guess, branch_priority)
    out = handler(None, time_limit_s, x0)
    if out is None:
        return None
    x, cost, status, nodes, bound, detail = out
    if x is not None and status not in ("optimal", "time_limit_incumbent",
                                        "node_limit_incumbent"):
        x = None
    gap = (float("inf") if x is None else
           max(0.0, (cost - bound) / max(1.0, abs(cost))) if np.isfinite(bound) else
           (0.0 if status == "optimal" else float("inf")))
    return MiqpResult(x, cost, status, "bnb", s.var_index, n=s.n,
                      solve_time_s=time.perf_counter() - t0, nodes=nodes, detail=detail,
                      mip_gap=gap, bound=bound)


def _solve_bnb(handler, data, time_limit_s, x0, branch_priority, node_limit, cache):
    if handler is not None and node_limit is None:
        out = handler(data, time_limit_s, x0)
        if out is not None:
            return out
    return solve_data(data, "bnb", time_limit_s, x0, branch_priority, node_limit, cache)


# ----------------------------------------------------------------------------- interface
class BackendOutput(NamedTuple):
    """What every backend returns; :func:`solve` turns it into a :class:`MiqpResult`."""

    x: np.ndarray | None   # full point in ``prog.decision_variables()`` order, or None
    cost: float
    status: str            # one of ``solvers.result.STATUSES``
    nodes: int
    bound: float           # proven lower bound (-inf if none)
    detail: str


@dataclass(frozen=True)
class SolveRequest:
    """One solve, as :func:`solve` hands it to a backend."""

    prog: object                 # the MathematicalProgram
    data: MiqpData               # its matrix form
    time_limit_s: float | None
    x0: np.ndarray | None        # checked initial guess
    branch_priority: object
    node_limit: int | None
    condense: bool | None        # gurobipy only
    structured: object           # bnb only (see :func:`solve`)


class Backend:
    """One solver behind the seam: :meth:`probe` says whether it is usable here,
    :meth:`solve` returns a :class:`BackendOutput` (``_TooLarge`` if a size-limited licence
    refuses the model)."""

    name = ""

    def probe(self) -> tuple[bool, str]:
        return _probe(self.name)

    def solve(self, req: SolveRequest) -> BackendOutput:
        raise NotImplementedError


class _BnbBackend(Backend):
    name = "bnb"

    def solve(self, req):
        return BackendOutput(*_solve_bnb(req.structured, req.data, req.time_limit_s, req.x0,
                                         req.branch_priority, req.node_limit,
                                         req.data.meta["structure"].solver_cache))


class _GurobipyBackend(Backend):
    name = "gurobipy"

    def solve(self, req):
        return BackendOutput(*_solve_gurobipy(req.data, req.time_limit_s, req.x0,
                                              req.branch_priority, req.node_limit,
                                              req.condense))


class _ScipBackend(Backend):
    name = "scip"

    def solve(self, req):
        return BackendOutput(*_solve_scip(req.data, req.time_limit_s, req.x0,
                                          req.branch_priority, req.node_limit))


class _DrakeSolverBackend(Backend):
    def __init__(self, name: str):
        self.name = name

    def solve(self, req):
        return BackendOutput(*_solve_drake(req.prog, self.name, req.time_limit_s, req.x0,
                                           req.node_limit))


class _DrakeBnbBackend(Backend):
    name = "drake-bnb"

    def solve(self, req):
        try:
            return BackendOutput(*_solve_drake_bnb(req.prog, req.node_limit))
        except Exception as e:  # noqa: BLE001 - reported as the step's status
            return BackendOutput(None, float("inf"), "error", 0, -float("inf"),
                                 f"MixedIntegerBranchAndBound failed: {type(e).__name__}: {e}")


#: The backend objects by name (one per entry of :data:`BACKENDS`).
BACKEND_OBJECTS: dict[str, Backend] = {b.name: b for b in (
    _BnbBackend(), _GurobipyBackend(), _ScipBackend(), _DrakeSolverBackend("drake-gurobi"),
    _DrakeSolverBackend("drake-mosek"), _DrakeBnbBackend())}
assert tuple(BACKEND_OBJECTS) == BACKENDS
#: What ``backend="auto"`` tries, in order (the first usable one; gurobipy may refuse a model).
AUTO_ORDER = ("drake-gurobi", "drake-mosek", "gurobipy", "bnb")


def solve(prog, backend="auto", time_limit_s=None, initial_guess=None, branch_priority=None,
          node_limit=None, condense=None, structured=None):
    """Solve a mixed-binary convex QP given as a Drake ``MathematicalProgram``.

    Parameters
    ----------
    prog : pydrake.solvers.MathematicalProgram
        Continuous and binary variables; LinearConstraint,
        LinearEqualityConstraint, BoundingBoxConstraint; convex QuadraticCost
        and LinearCost.  The matrix form is re-extracted on every call (fast,
        structure cached per program), so the program may be updated in place
        between calls.
    backend : str, optional
        ``'auto'`` (default) or one of :data:`BACKENDS`.
    time_limit_s : float, optional
        Wall-time limit of the solver.
    initial_guess : array_like, optional
        Full vector in ``prog.decision_variables()`` order (e.g. the shifted
        previous plan), used as first incumbent / MIP start.
    branch_priority : array_like of int, optional
        One entry per decision variable; higher branches first.
    node_limit : int, optional
        Maximum number of branch-and-bound nodes.
    condense : bool or None, optional
        gurobipy only: force / forbid the condensed formulation
        (default: decide from the licence size limit).
    structured : callable, optional
        ``bnb`` only (also when ``auto`` resolves to it), ignored with a ``node_limit``: a
        structure-exploiting solver for this program as it is now,
        ``structured(data, time_limit_s, initial_guess) -> (x, cost, status, nodes, bound,
        detail)`` or None to decline (the generic branch-and-bound then runs); e.g.
        ``StructuredMergeBnb(miqp).bound(miqp.update(...))``
        (:mod:`aimpc_drake.solvers.merge_bnb`).  Passed explicitly: nothing is registered.

    Returns
    -------
    MiqpResult

    Raises
    ------
    ValueError
        Unsupported program content, or bad argument sizes.
    BackendUnavailableError
        The requested backend is not usable (subclass of ValueError).
    """
    t0 = time.perf_counter()
    if backend != "auto" and backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose 'auto' or one of {BACKENDS}")
    if backend != "auto":
        _require(backend)
    if structured is not None and getattr(structured, "prog", prog) is not prog:
        raise ValueError("structured: the handler belongs to another program")
    if backend == "bnb" and node_limit is None and structured is not None:
        # The structured path needs no matrix form (it checks its point against the program's
        # own bindings): skip the extraction (about 3 ms at N = 15).
        res = _solve_structured_first(prog, structured, time_limit_s, initial_guess,
                                      branch_priority, t0)
        if res is not None:
            return res
    data = extract(prog)
    s = data.meta["structure"]
    x0 = _checked_guess(data.n, initial_guess, branch_priority)
    req = SolveRequest(prog, data, time_limit_s, x0, branch_priority, node_limit, condense,
                       structured)
    notes = ""
    out = None
    if backend == "auto":
        for name in AUTO_ORDER:
            if not _probe(name)[0]:
                continue
            try:
                out = BACKEND_OBJECTS[name].solve(req)
            except _TooLarge as e:  # gurobipy's licence: try the next backend
                notes = f"gurobipy refused the model even condensed ({e}); "
                continue
            backend = name
            break
        if out is None:
            raise BackendUnavailableError(f"no backend of {AUTO_ORDER} is usable here")
    else:
        try:
            out = BACKEND_OBJECTS[backend].solve(req)
        except _TooLarge as e:
            out = BackendOutput(None, float("inf"), "error", 0, -float("inf"),
                                f"gurobipy licence refuses the model even condensed: {e}")
    x, cost, status, nodes, bound, detail = out
    if x is not None and status not in ("optimal", "time_limit_incumbent",
                                        "node_limit_incumbent"):
        x = None
    if x is not None and backend != "bnb":
        cost = data.objective(x)
    gap = (float("inf") if x is None else
           max(0.0, (cost - bound) / max(1.0, abs(cost))) if np.isfinite(bound) else
           (0.0 if status == "optimal" else float("inf")))
    return MiqpResult(x, cost, status, backend, s.var_index, n=data.n,
                      solve_time_s=time.perf_counter() - t0, nodes=nodes,
                      detail=notes + detail, mip_gap=gap, bound=bound)
