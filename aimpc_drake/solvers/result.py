"""Result type of :func:`aimpc_drake.solvers.solve`.

:class:`MiqpResult` reads like Drake's ``MathematicalProgramResult`` (which
cannot be filled from Python for programs with binaries).

Status strings (``MiqpResult.status``) and their semantics:

============================  ============  ==============================
status                        is_success()  get_solution_result()
============================  ============  ==============================
``optimal``                   True          kSolutionFound
``time_limit_incumbent``      True          kIterationLimit
``node_limit_incumbent``      True          kIterationLimit
``time_limit_no_incumbent``   False         kIterationLimit
``node_limit_no_incumbent``   False         kIterationLimit
``infeasible``                False         kInfeasibleConstraints
``unbounded``                 False         kUnbounded
``error``                     False         kSolverSpecificError
============================  ============  ==============================

``is_success()`` is True exactly when a feasible point is available (note:
this differs from Drake, where it means "proven optimal"; test
``status == "optimal"`` for that).

``optimal`` means the backend proved the point optimal *within the time limit*, to its gap
tolerance; ``mip_gap`` is the gap that proof leaves: at most ``REL_GAP`` = 1e-6 for ``bnb``,
``gurobipy``, ``scip``, ``drake-gurobi``, ``drake-mosek``, about 1e-2 for ``drake-bnb`` (Drake's
fixed stopping tolerance).  A point proven optimal after the limit is ``time_limit_incumbent``;
``over_time_limit`` flags any result that took longer than ``time_limit_s``.
"""

from __future__ import annotations

import numpy as np

from pydrake.solvers import SolutionResult
from pydrake.symbolic import Expression, Variable, Evaluate

__all__ = ["MiqpResult", "STATUSES"]

_SR = {
    "optimal": SolutionResult.kSolutionFound,
    "time_limit_incumbent": SolutionResult.kIterationLimit,
    "node_limit_incumbent": SolutionResult.kIterationLimit,
    "time_limit_no_incumbent": SolutionResult.kIterationLimit,
    "node_limit_no_incumbent": SolutionResult.kIterationLimit,
    "infeasible": SolutionResult.kInfeasibleConstraints,
    "unbounded": SolutionResult.kUnbounded,
    "error": SolutionResult.kSolverSpecificError,
}

#: All status strings a :class:`MiqpResult` can carry.
STATUSES = tuple(_SR)

_SUCCESS = ("optimal", "time_limit_incumbent", "node_limit_incumbent")


class MiqpResult:
    """Result of a mixed-integer QP solve.

    Parameters
    ----------
    x : numpy.ndarray or None
        Solution in the order of ``prog.decision_variables()`` (NaN-filled if
        no feasible point is known).
    cost : float
        Objective value of ``x`` including constant terms (``inf`` if none).
    status : str
        One of :data:`STATUSES`.
    backend : str
        Name of the backend actually used.
    var_index : dict
        Map ``Variable.get_id() -> column``.
    solve_time_s : float
        Wall time of the solve including extraction.
    nodes : int
        Branch-and-bound nodes explored (0 if unknown).
    detail : str
        Free text (gap reached, formulation used, licence problems, ...).
    mip_gap : float
        Final relative gap ``(incumbent - bound) / max(1, |incumbent|)``
        (``inf`` if no incumbent).
    bound : float
        Best proven lower bound on the optimal cost (``-inf`` if unknown).
    time_limit_s : float or None
        The time limit the solve was given (None: none).
    """

    def __init__(self, x, cost, status, backend, var_index, n=None, solve_time_s=0.0,
                 nodes=0, detail="", mip_gap=float("inf"), bound=-float("inf"),
                 time_limit_s=None):
        if status not in _SR:
            raise ValueError(f"unknown status {status!r}")
        if x is None:
            x = np.full(len(var_index) if n is None else n, np.nan)
        self._x = np.asarray(x, dtype=float)
        self._cost = float(cost) if self_success(status) else float(
            "-inf" if status == "unbounded" else "inf")
        self.status = status
        self.backend = backend
        self._var_index = var_index
        self.solve_time_s = float(solve_time_s)
        self.nodes = int(nodes)
        self.detail = detail
        self.mip_gap = float(mip_gap)
        self.bound = float(bound)
        self.time_limit_s = None if time_limit_s is None else float(time_limit_s)

    @property
    def over_time_limit(self) -> bool:
        """Whether the solve took longer than its time limit (False without one)."""
        return self.time_limit_s is not None and self.solve_time_s > self.time_limit_s

    # ------------------------------------------------------------------ Drake-like
    def is_success(self) -> bool:
        """True iff a feasible point is available (optimal or at a limit)."""
        return self_success(self.status)

    def get_solution_result(self) -> SolutionResult:
        """Drake ``SolutionResult`` corresponding to :attr:`status`."""
        return _SR[self.status]

    def get_x_val(self) -> np.ndarray:
        """Solution vector in the order of ``prog.decision_variables()``."""
        return self._x.copy()

    def get_optimal_cost(self) -> float:
        """Cost of the returned point incl. constants (``inf`` if infeasible)."""
        return self._cost

    def get_solver_id(self):  # pragma: no cover - convenience only
        """Name of the backend (string, not a Drake ``SolverId``)."""
        return self.backend

    def GetSolution(self, var=None):
        """Value of a variable, an array of variables or of expressions.

        Parameters
        ----------
        var : pydrake.symbolic.Variable, Expression, numpy.ndarray or None
            ``None`` returns the full vector (like Drake).

        Returns
        -------
        float or numpy.ndarray
            Same shape as ``var``.
        """
        if var is None:
            return self.get_x_val()
        if isinstance(var, Variable):
            return float(self._x[self._var_index[var.get_id()]])
        if isinstance(var, Expression):
            return float(Evaluate(np.array([var]), self._env(var.GetVariables()))[0, 0])
        arr = np.asarray(var, dtype=object)
        flat = arr.reshape(-1)
        if all(isinstance(v, Variable) for v in flat):
            idx = np.fromiter((self._var_index[v.get_id()] for v in flat), dtype=np.int64,
                              count=flat.size)
            return self._x[idx].reshape(arr.shape)
        exprs = np.array([v if isinstance(v, Expression) else Expression(v) for v in flat],
                         dtype=object)
        vars_ = set()
        for e in exprs:
            vars_.update(e.GetVariables())
        vals = Evaluate(exprs.reshape(-1, 1), self._env(vars_))
        return np.asarray(vals, dtype=float).reshape(arr.shape)

    def _env(self, variables):
        return {v: float(self._x[self._var_index[v.get_id()]]) for v in variables}

    def __repr__(self):
        return (f"MiqpResult(status={self.status!r}, backend={self.backend!r}, "
                f"cost={self._cost:.6g}, nodes={self.nodes}, gap={self.mip_gap:.2g}, "
                f"time={self.solve_time_s * 1e3:.1f} ms)")


def self_success(status: str) -> bool:
    """Whether ``status`` means a feasible point is available."""
    return status in _SUCCESS
