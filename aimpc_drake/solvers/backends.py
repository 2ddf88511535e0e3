"""The solver seam: the backend registry and the :func:`solve` entry point.

One module per backend (``backend_bnb``, ``backend_gurobipy``, ``backend_scip``,
``backend_drake``) implements the interface of :mod:`aimpc_drake.solvers.backend_base`; this
module only names them, probes them (once per process) and dispatches.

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

import numpy as np

from .backend_base import (Backend, BackendOutput, BackendUnavailableError, ModelTooLarge,
                           SolveRequest)
from .backend_bnb import BnbBackend, solve_bnb
from .backend_drake import DrakeBnbBackend, DrakeSolverBackend
from .backend_gurobipy import GurobipyBackend, solve_gurobipy
from .backend_scip import ScipBackend, solve_scip
from .extract import MiqpData, extract, structure_once
from .result import MiqpResult

__all__ = ["solve", "available_backends", "BACKENDS", "BackendUnavailableError",
           "solve_data", "Backend", "BackendOutput", "SolveRequest", "BACKEND_OBJECTS",
           "probe"]

#: All backend names.
BACKENDS = ("bnb", "gurobipy", "scip", "drake-gurobi", "drake-mosek", "drake-bnb")

#: Probe answers, once per process: a pure cache keyed by the backend name (what is installed
#: and licensed does not change while the process runs).
_AVAIL: dict[str, tuple[bool, str]] = {}


def probe(name: str) -> tuple[bool, str]:
    """(usable, why not) of backend ``name``, probed once per process."""
    if name not in _AVAIL:
        _AVAIL[name] = BACKEND_OBJECTS[name].probe()
    return _AVAIL[name]


def available_backends():
    """Names of the backends usable right now (probed lazily, cached).

    Returns
    -------
    list of str
    """
    return [b for b in BACKENDS if probe(b)[0]]


def _require(name):
    ok, why = probe(name)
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
        return solve_bnb(None, data, time_limit_s, initial_guess, branch_priority, node_limit,
                         cache)
    if backend == "gurobipy":
        _require("gurobipy")
        return solve_gurobipy(data, time_limit_s, initial_guess, branch_priority,
                              node_limit, condense_mode)
    if backend == "scip":
        _require("scip")
        return solve_scip(data, time_limit_s, initial_guess, branch_priority, node_limit)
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
    """The structured handler without extraction; None if it declines.  The program's bindings
    are read once (``extract.structure_once``): a structured search assumes them fixed."""
    s = structure_once(prog)
    x0 = _checked_guess(s.n, initial_guess, branch_priority)
    out = handler(None, time_limit_s, x0)
    if out is None:
        return None
    return _result(out, "bnb", s.var_index, s.n, time_limit_s, t0)


def _result(out: BackendOutput, backend, var_index, n, time_limit_s, t0, objective=None,
            notes="") -> MiqpResult:
    """A backend's output as a :class:`MiqpResult`: the point only with a usable status, its
    cost from ``objective`` (if given), the relative gap from the bound, and the time limit
    checked after the fact.

    A backend that cannot stop at the limit (``drake-bnb``) or overruns it may still prove its
    point optimal: that point is the solver's optimum, but it came after the limit, so its
    status is ``time_limit_incumbent`` (with the same point, gap and bound) and ``detail`` says
    by how much.  ``MiqpResult.over_time_limit`` flags every result that took longer than the
    limit, whatever its status."""
    x, cost, status, nodes, bound, detail = out
    if x is not None and status not in ("optimal", "time_limit_incumbent",
                                        "node_limit_incumbent"):
        x = None
    if x is not None and objective is not None:
        cost = objective(x)
    gap = (float("inf") if x is None else
           max(0.0, (cost - bound) / max(1.0, abs(cost))) if np.isfinite(bound) else
           (0.0 if status == "optimal" else float("inf")))
    elapsed = time.perf_counter() - t0
    over = time_limit_s is not None and elapsed > time_limit_s
    if over:
        late = f"over the time limit: {elapsed:.3g} s > {time_limit_s:g} s"
        if status == "optimal":
            status = "time_limit_incumbent"
            late += " (the backend's optimum, returned late)"
        detail = f"{detail}; {late}" if detail else late
    return MiqpResult(x, cost, status, backend, var_index, n=n, solve_time_s=elapsed,
                      nodes=nodes, detail=notes + detail, mip_gap=gap, bound=bound,
                      time_limit_s=time_limit_s)



#: The backend objects by name (one per entry of :data:`BACKENDS`).
BACKEND_OBJECTS: dict[str, Backend] = {b.name: b for b in (
    BnbBackend(), GurobipyBackend(), ScipBackend(), DrakeSolverBackend("drake-gurobi"),
    DrakeSolverBackend("drake-mosek"), DrakeBnbBackend())}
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
        Wall-time limit of the solve (extraction included).  Checked again on the result: a
        point proven optimal after the limit has status ``time_limit_incumbent`` (``detail``
        says by how much; ``drake-bnb`` cannot stop at a limit, so it is only checked).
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
        On this path the program's bindings are read once per program: its coefficients and
        bounds may change between calls, its constraints and costs may not (the structured
        searches read them once too).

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
            if not probe(name)[0]:
                continue
            try:
                out = BACKEND_OBJECTS[name].solve(req)
            except ModelTooLarge as e:  # gurobipy's licence: try the next backend
                notes = f"gurobipy refused the model even condensed ({e}); "
                continue
            backend = name
            break
        if out is None:
            raise BackendUnavailableError(f"no backend of {AUTO_ORDER} is usable here")
    else:
        try:
            out = BACKEND_OBJECTS[backend].solve(req)
        except ModelTooLarge as e:
            out = BackendOutput(None, float("inf"), "error", 0, -float("inf"),
                                f"gurobipy licence refuses the model even condensed: {e}")
    return _result(out, backend, s.var_index, data.n, time_limit_s, t0,
                   objective=None if backend == "bnb" else data.objective, notes=notes)
