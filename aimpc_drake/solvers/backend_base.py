"""The backend interface of the solver seam (:mod:`aimpc_drake.solvers.backends`).

A backend is an object with a ``name``, :meth:`Backend.probe` (is it usable here, and why not)
and :meth:`Backend.solve` (a :class:`SolveRequest` -> a :class:`BackendOutput`).  One module
per backend implements it: ``backend_bnb``, ``backend_gurobipy``, ``backend_scip``,
``backend_drake``; ``backends`` holds the registry and :func:`~aimpc_drake.solvers.solve`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .extract import MiqpData


class BackendUnavailableError(ValueError):
    """A backend was requested explicitly but cannot be used."""


class ModelTooLarge(Exception):
    """A size-limited licence (gurobipy's) refuses the model even in condensed form."""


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
    """One solver behind the seam: :meth:`probe` says whether it is usable here (the seam
    caches the answer per process: ``backends.probe``), :meth:`solve` returns a
    :class:`BackendOutput` (``ModelTooLarge`` if a size-limited licence refuses the model)."""

    name = ""

    def probe(self) -> tuple[bool, str]:
        """(usable, why not): imports the solver and checks its licence; not cached."""
        raise NotImplementedError

    def solve(self, req: SolveRequest) -> BackendOutput:
        raise NotImplementedError
