"""Fault injection for robustness studies: failed solves and faulty NV observations.

Every decision is a pure function of (``seed``, kind, control-step index k = round(t / dt)), so a
run with faults is exactly reproducible and two systems asking about the same step agree.

* :class:`FaultInjector` decides which fault fires at step k and draws the observation noise;
* :func:`faulty_solve` wraps the solver seam for the ego's MIQP (``solver_*`` kinds);
* :class:`NvObservationFaults` is a LeafSystem between the NV plant and the systems that
  *observe* the NV (the ego controller and the estimator; ``obs_*`` kinds).  The plants and the
  NV's own controller keep the true state.

Because the schedule is a pure function of the step, the ego controller and the estimator know
which of their observations were dropped or held without an extra port (as a real system knows a
measurement is stale from its timestamp); the noise they cannot know.  Counts of what was injected
are in the ego controller's step records (``StepRecord.faults``, summarised by
:func:`faults_injected`) and in the ``fault_counts`` port of :class:`NvObservationFaults`.
"""

from __future__ import annotations

from collections import Counter
from typing import Callable, Iterable

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .params import FAULT_KINDS, FaultParams, Scenario
from .solvers import MiqpResult

SOLVER_KINDS = tuple(k for k in FAULT_KINDS if k.startswith("solver_"))
OBS_KINDS = ("obs_noise", "obs_drop", "obs_hold")   # order of the ``obs_faults`` flags


class InjectedSolverError(RuntimeError):
    """Raised by :func:`faulty_solve` for the ``solver_fail`` fault."""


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


class NvObservationFaults(LeafSystem):
    """The NV state as the ego's controller and estimator observe it, with ``obs_*`` faults.

    Input ``nv_state`` (3: s, v, a); outputs ``nv_observed`` (3, direct feedthrough from
    ``nv_state``) and ``obs_faults`` (3 flags for ``obs_noise``, ``obs_drop``, ``obs_hold`` at the
    current step).  Step k = round(t / dt): ``obs_drop`` gives NaN, ``obs_hold`` the last
    delivered observation (the true state if none yet), ``obs_noise`` adds Gaussian noise
    (``FaultParams.obs_noise_sigma``); drop wins over hold, hold over noise.

    A periodic update (period dt, offset 0) stores the observation delivered at t_k (the next
    hold value) and counts the faults; like every update at t_k it reads the pre-update state,
    so what it stores is exactly what the controllers saw at t_k.
    """

    def __init__(self, scenario: Scenario):
        super().__init__()
        self.set_name("nv_observation_faults")
        self._inj = FaultInjector(scenario.faults, scenario.dt_s)
        self._in = self.DeclareVectorInputPort("nv_state", 3)
        # [valid 0/1, s, v, a] of the last delivered finite observation.
        self._last = self.DeclareDiscreteState(np.array([0.0, np.nan, np.nan, np.nan]))
        self._counts = self.DeclareDiscreteState(np.zeros(len(OBS_KINDS)))
        self.DeclareVectorOutputPort("nv_observed", 3, self._calc_obs)
        self.DeclareVectorOutputPort("obs_faults", len(OBS_KINDS), self._calc_flags,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareStateOutputPort("fault_counts", self._counts)
        self.DeclarePeriodicUnrestrictedUpdateEvent(scenario.dt_s, 0.0, self._update)

    def _flags(self, t: float) -> np.ndarray:
        return np.array(self._inj.obs_flags(self._inj.step(t)), float)

    def _observe(self, context) -> np.ndarray:
        x = np.asarray(self._in.Eval(context), float).copy()
        noise, drop, hold = self._flags(context.get_time())
        if drop:
            return np.full(3, np.nan)
        if hold:
            last = context.get_discrete_state(self._last).value()
            return last[1:].copy() if last[0] == 1.0 else x
        if noise:
            return x + self._inj.noise(self._inj.step(context.get_time()))
        return x

    def _calc_obs(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._observe(context))

    def _calc_flags(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._flags(context.get_time()))

    def _update(self, context, state) -> None:
        obs = self._observe(context)
        if np.all(np.isfinite(obs)):
            state.get_mutable_discrete_state(self._last).set_value(np.r_[1.0, obs])
        counts = context.get_discrete_state(self._counts).value() + self._flags(
            context.get_time())
        state.get_mutable_discrete_state(self._counts).set_value(counts)


def faults_injected(steps: Iterable) -> dict[str, int]:
    """Count of injected faults by kind over the ego controller's step records."""
    c = Counter()
    for s in steps:
        c.update(getattr(s, "faults", ()))
    return {k: int(c[k]) for k in FAULT_KINDS if c[k]}
