"""Backends of Drake's own solvers: ``drake-gurobi``, ``drake-mosek`` (when ``available()``
and ``enabled()``) and ``drake-bnb``, pydrake's ``MixedIntegerBranchAndBound`` over Clarabel
(a reference only: ~1 s per solve).

``drake-bnb`` takes no time limit (``MixedIntegerBranchAndBound`` has none; the seam marks a
result that comes after the limit, see :func:`aimpc_drake.solvers.solve`), and its
``kSolutionFound`` is not a proof to our gap ``REL_GAP``: Drake's search stops once the
incumbent is within an absolute gap of 1e-2 *or* a relative gap of 1e-2 of its lower bound
(``absolute_gap_tol_``, ``relative_gap_tol_`` in ``branch_and_bound.h``; pydrake exposes neither,
nor the bound).  Such a result keeps status ``optimal`` with the gap its tolerance allows as
``mip_gap`` (about 1e-2), so it does not count as proven to ``REL_GAP``."""

from __future__ import annotations

import numpy as np
from pydrake.solvers import (ClarabelSolver, GurobiSolver, MixedIntegerBranchAndBound,
                             MosekSolver, SolutionResult, SolverOptions)

from .backend_base import Backend, BackendOutput
from .bnb import REL_GAP


def solve_drake(prog, name, time_limit_s, x0, node_limit):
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


#: Drake's fixed stopping tolerances of ``MixedIntegerBranchAndBound`` (``branch_and_bound.h``):
#: it stops when ``upper - lower < 1e-2`` or ``(upper - lower) / |lower| < 1e-2``.
DRAKE_BNB_ABS_GAP = 1e-2
DRAKE_BNB_REL_GAP = 1e-2


def drake_bnb_bound(cost: float) -> float:
    """The lowest optimal cost Drake's stopping rule leaves possible for an incumbent ``cost``.

    Either the absolute gap is below ``DRAKE_BNB_ABS_GAP``, or the gap is below
    ``DRAKE_BNB_REL_GAP * |lower|`` and ``|lower| <= |cost| + gap``, so the gap is at most
    ``max(abs, rel |cost| / (1 - rel))``."""
    return cost - max(DRAKE_BNB_ABS_GAP, DRAKE_BNB_REL_GAP * abs(cost) / (1 - DRAKE_BNB_REL_GAP))


def solve_drake_bnb(prog, node_limit):
    opts = MixedIntegerBranchAndBound.Options()
    if node_limit is not None:
        opts.max_explored_nodes = int(node_limit)
    bnb = MixedIntegerBranchAndBound(prog, ClarabelSolver().solver_id(), opts)
    sr = bnb.Solve()
    if sr == SolutionResult.kSolutionFound:
        x = np.asarray(bnb.GetSolution(prog.decision_variables()), dtype=float).reshape(-1)
        cost = float(bnb.GetOptimalCost())
        return x, cost, "optimal", 0, drake_bnb_bound(cost), \
            f"drake-bnb {sr} (Drake's stopping gap: 1e-2 absolute or relative)"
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


class DrakeSolverBackend(Backend):
    """``drake-gurobi`` or ``drake-mosek``."""

    def __init__(self, name: str):
        self.name = name

    def probe(self):
        cls = GurobiSolver if self.name == "drake-gurobi" else MosekSolver
        try:
            if not cls().available():
                return False, f"{cls.__name__} not compiled into this Drake build"
            if not cls().enabled():
                return False, f"{cls.__name__} not enabled (licence missing)"
        except Exception as e:  # noqa: BLE001 - licence errors
            return False, f"{type(e).__name__}: {e}"
        return True, ""

    def solve(self, req):
        return BackendOutput(*solve_drake(req.prog, self.name, req.time_limit_s, req.x0,
                                          req.node_limit))


class DrakeBnbBackend(Backend):
    name = "drake-bnb"

    def probe(self):
        try:
            ok = ClarabelSolver().available() and ClarabelSolver().enabled()
        except Exception as e:  # noqa: BLE001
            return False, f"{type(e).__name__}: {e}"
        return ok, "" if ok else "ClarabelSolver not available"

    def solve(self, req):
        try:
            return BackendOutput(*solve_drake_bnb(req.prog, req.node_limit))
        except Exception as e:  # noqa: BLE001 - reported as the step's status
            return BackendOutput(None, float("inf"), "error", 0, -float("inf"),
                                 f"MixedIntegerBranchAndBound failed: {type(e).__name__}: {e}")
