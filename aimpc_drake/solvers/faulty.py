"""The solver seam with injected ``solver_*`` faults (robustness studies; see
:mod:`aimpc_drake.faults` for the fault schedule)."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..faults import FaultInjector, InjectedSolverError
from .result import MiqpResult


def faulty_solve(solve: Callable, injector: FaultInjector | None, k: int, prog, **kwargs
                 ) -> tuple[MiqpResult | None, str | None]:
    """``solve(prog, **kwargs)`` with the solver fault of step k applied.

    Returns ``(result, kind)``; ``result`` is None for ``solver_none`` and ``solver_fail``
    raises :class:`InjectedSolverError` (the caller must cope with both).
    """
    kind = injector.solver_fault(k) if injector is not None else None
    if kind is None:
        return solve(prog, **kwargs), None
    if kind == "solver_fail":
        raise InjectedSolverError("injected fault: solver_fail")
    if kind == "solver_none":
        return None, kind
    n = prog.num_vars()
    var_index = {v.get_id(): i for i, v in enumerate(prog.decision_variables())}
    if kind == "solver_garbage":
        # Claims success with an unusable point: the controller must not apply it.
        return MiqpResult(np.full(n, np.nan), 0.0, "optimal", "none", var_index, n=n,
                          detail="injected fault: solver_garbage"), kind
    if kind == "solver_timeout":
        return MiqpResult(None, np.inf, "time_limit_no_incumbent", "none", var_index, n=n,
                          detail="injected fault: solver_timeout (no incumbent)"), kind
    # solver_timeout_incumbent: stop after one node, i.e. keep whatever incumbent the root
    # (and the warm start) gave; relabel the node limit as the time limit it stands for.
    kw = dict(kwargs)
    kw["node_limit"] = 1
    res = solve(prog, **kw)
    status = {"node_limit_incumbent": "time_limit_incumbent",
              "node_limit_no_incumbent": "time_limit_no_incumbent"}.get(res.status, res.status)
    out = MiqpResult(res.get_x_val() if res.is_success() else None, res.get_optimal_cost(),
                     status, res.backend, var_index, n=n, solve_time_s=res.solve_time_s,
                     nodes=res.nodes, detail=f"injected fault: solver_timeout_incumbent "
                     f"(node limit 1, backend said {res.status}); {res.detail}",
                     mip_gap=res.mip_gap, bound=res.bound)
    return out, kind
