"""Fault injection for robustness studies: failed solves and faulty NV observations.

Every decision is a pure function of (``seed``, kind, control-step index k = round(t / dt)), so a
run with faults is exactly reproducible and two systems asking about the same step agree.

* :class:`FaultInjector` decides which fault fires at step k and draws the observation noise;
* :func:`aimpc_drake.solvers.faulty.faulty_solve` wraps the solver seam for the ego's MIQP
  (``solver_*`` kinds);
* :class:`aimpc_drake.systems.observation_faults.NvObservationFaults` is a LeafSystem between the NV plant and the systems that
  *observe* the NV (the ego controller and the estimator; ``obs_*`` kinds).  The plants and the
  NV's own controller keep the true state.

Because the schedule is a pure function of the step, the ego controller and the estimator know
which of their observations were dropped or held without an extra port (as a real system knows a
measurement is stale from its timestamp); the noise they cannot know.  Counts of what was injected
are in the ego controller's step records (``StepRecord.faults``, summarised by
:func:`faults_injected`) and in the ``fault_counts`` port of ``NvObservationFaults``.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable

import numpy as np

from .params import FAULT_KINDS, FaultParams

SOLVER_KINDS = tuple(k for k in FAULT_KINDS if k.startswith("solver_"))
OBS_KINDS = ("obs_noise", "obs_drop", "obs_hold")   # order of the ``obs_faults`` flags


class InjectedSolverError(RuntimeError):
    """Raised by :func:`aimpc_drake.solvers.faulty.faulty_solve` for the ``solver_fail`` fault."""


class FaultInjector:
    """Deterministic per-step fault decisions for one :class:`FaultParams`."""

    def __init__(self, faults: FaultParams, dt_s: float):
        self.faults = faults
        self.dt_s = float(dt_s)

    def step(self, t: float) -> int:
        return int(round(float(t) / self.dt_s))

    def _rng(self, kind: str, k: int) -> np.random.Generator:
        spec = self.faults.specs[kind]
        return np.random.default_rng([spec.seed, FAULT_KINDS.index(kind), max(k, 0)])

    def fires(self, kind: str, k: int) -> bool:
        rate = self.faults.rate(kind)
        if rate <= 0.0:
            return False
        return bool(self._rng(kind, k).random() < rate)

    def noise(self, k: int) -> np.ndarray:
        """The ``obs_noise`` sample for step k (a second draw of the same stream)."""
        rng = self._rng("obs_noise", k)
        rng.random()
        return rng.standard_normal(3) * np.asarray(self.faults.obs_noise_sigma, float)

    def obs_flags(self, k: int) -> tuple[bool, bool, bool]:
        """(noise, drop, hold) at step k; drop wins over hold, hold over noise."""
        drop = self.fires("obs_drop", k)
        hold = (not drop) and self.fires("obs_hold", k)
        noise = (not drop and not hold) and self.fires("obs_noise", k)
        return noise, drop, hold

    def obs_faults(self, k: int) -> tuple[str, ...]:
        """Names of the observation faults at step k."""
        return tuple(n for n, f in zip(OBS_KINDS, self.obs_flags(k)) if f)

    def solver_fault(self, k: int) -> str | None:
        """The first solver fault kind firing at step k (in :data:`SOLVER_KINDS` order)."""
        for kind in SOLVER_KINDS:
            if self.fires(kind, k):
                return kind
        return None


def faults_injected(steps: Iterable) -> dict[str, int]:
    """Count of injected faults by kind over the ego controller's step records."""
    c = Counter()
    for s in steps:
        c.update(getattr(s, "faults", ()))
    return {k: int(c[k]) for k in FAULT_KINDS if c[k]}
