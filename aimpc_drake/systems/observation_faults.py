"""The NV's observed state with ``obs_*`` faults (see :mod:`aimpc_drake.faults`)."""

from __future__ import annotations

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, LeafSystem

from ..faults import OBS_KINDS, FaultInjector
from ..params import FaultParams, Scenario
from ._naming import default_name

#: Named views: the ``obs_faults`` flags / ``fault_counts`` (one entry per kind of
#: ``faults.OBS_KINDS``) and the held-observation state.
ObsFaults = namedview("ObsFaults", OBS_KINDS)
LastObservation = namedview("LastObservation", ("valid", "s", "v", "a"))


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

    def __init__(self, faults: FaultParams, dt_s: float, *, name: str | None = None):
        super().__init__()
        self.set_name(name or default_name("nv_observation_faults"))
        self._inj = FaultInjector(faults, dt_s)
        self._in = self.DeclareVectorInputPort("nv_state", 3)
        # [valid 0/1, s, v, a] of the last delivered finite observation (LastObservation).
        self._last = self.DeclareDiscreteState(np.array([0.0, np.nan, np.nan, np.nan]))
        self._counts = self.DeclareDiscreteState(np.zeros(len(OBS_KINDS)))
        self.DeclareVectorOutputPort("nv_observed", 3, self._calc_obs)
        self.DeclareVectorOutputPort("obs_faults", len(OBS_KINDS), self._calc_flags,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareStateOutputPort("fault_counts", self._counts)
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt_s, 0.0, self._update)

    @classmethod
    def from_scenario(cls, scenario: Scenario, **kwargs) -> "NvObservationFaults":
        """The fault system of a Scenario: ``faults`` and ``dt_s``."""
        return cls(scenario.faults, scenario.dt_s, **kwargs)

    def _flags(self, t: float) -> np.ndarray:
        return np.array(self._inj.obs_flags(self._inj.step(t)), float)

    def _observe(self, context) -> np.ndarray:
        x = np.asarray(self._in.Eval(context), float).copy()
        noise, drop, hold = self._flags(context.get_time())
        if drop:
            return np.full(3, np.nan)
        if hold:
            last = LastObservation(context.get_discrete_state(self._last).value())
            return np.array([last.s, last.v, last.a]) if last.valid == 1.0 else x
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
