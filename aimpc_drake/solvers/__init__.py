"""Solver seam: mixed-binary convex QPs given as Drake ``MathematicalProgram``.

>>> from aimpc_drake.solvers import solve, MiqpResult, available_backends, BACKENDS
>>> res = solve(prog, backend="auto", time_limit_s=None, initial_guess=None,
...             branch_priority=None, node_limit=None)      # doctest: +SKIP

:mod:`aimpc_drake.solvers.backends` is the registry; each backend is one module
(``backend_bnb``, ``backend_gurobipy``, ``backend_scip``, ``backend_drake``) implementing
:class:`~aimpc_drake.solvers.backend_base.Backend`.
See :mod:`aimpc_drake.solvers.result` for the status strings,
:mod:`aimpc_drake.solvers.bnb` for the exact OSQP branch-and-bound and
:mod:`aimpc_drake.solvers.condense` for the condensed formulation used with
size-limited Gurobi licences.
"""

from .result import MiqpResult, STATUSES
from .extract import MiqpData, extract
from .condense import condense, Condensed
from .bnb import solve_bnb_data, REL_GAP, FEAS_TOL
from .backends import (solve, solve_data, available_backends, BACKENDS,
                       BackendUnavailableError, Backend, BackendOutput, SolveRequest,
                       BACKEND_OBJECTS)

__all__ = ["solve", "MiqpResult", "available_backends", "BACKENDS", "BackendUnavailableError", "Backend", "BackendOutput", "SolveRequest", "BACKEND_OBJECTS",
           "STATUSES", "MiqpData", "extract", "condense", "Condensed", "solve_data",
           "solve_bnb_data", "REL_GAP", "FEAS_TOL"]
