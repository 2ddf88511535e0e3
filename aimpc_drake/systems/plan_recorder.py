"""``PlanRecorder``: what the ego controller planned at each MPC step, as it was at that step.

Inputs: ``ego_plan`` ((N+1)*5) and ``nv_plan`` ((N+1)*3K) from the ego controller, and
``alpha`` (3K, optional: the NV weights the controller uses; unconnected means none).  One periodic unrestricted update
at the controller's own times ``k dt`` writes into the recorder's abstract state.  All
unrestricted updates at one time see the same context, so at ``k dt`` the recorder reads the
``alpha`` that the controller's update at ``k dt`` uses, and the plans of step ``k - 1`` (which
that update is about to replace).  `assemble` shifts them back by one step and takes the last
step's plans from the controller's outputs after the run.

An update at the controller's own times adds no integration step boundary, so recording changes
no number of the run (tested: trajectories identical with and without it).  A step whose
controller had no plan (a safe stop) records NaN plans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from ._naming import default_name


@dataclass(frozen=True)
class RecordedPlans:
    t: np.ndarray      # (steps,) step times t_k
    alpha: np.ndarray  # (steps, K, 3) alpha used at t_k (NaN where none is connected)
    ego: np.ndarray    # (steps, N+1, 5) the ego plan made at t_k
    nv: np.ndarray     # (steps, K, N+1, 3) the NV predictions made at t_k


@dataclass(frozen=True)
class _Log:
    t: tuple = ()
    alpha: tuple = ()
    ego_prev: tuple = ()  # plans of the previous step, as read at t_k
    nv_prev: tuple = ()

    def __deepcopy__(self, memo):
        # Frozen tuples of read-only arrays (see _record): Drake copies abstract state on every
        # update, and sharing the immutable log avoids copying every earlier plan each step.
        return self


class PlanRecorder(LeafSystem):
    def __init__(self, N: int, dt_s: float, n_nv: int = 1, *, name: str | None = None):
        super().__init__()
        self.set_name(name or default_name("plan_recorder"))
        self.N = int(N)
        self.K = K = int(n_nv)
        self._ego_in = self.DeclareVectorInputPort("ego_plan", (self.N + 1) * 5)
        self._nv_in = self.DeclareVectorInputPort("nv_plan", (self.N + 1) * 3 * K)
        self._alpha_in = self.DeclareVectorInputPort("alpha", 3 * K)
        self._state = self.DeclareAbstractState(AbstractValue.Make(_Log()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt_s, 0.0, self._record)

    def _record(self, context, state) -> None:
        r = context.get_abstract_state(self._state).get_value()
        a = (np.asarray(self._alpha_in.Eval(context), float).copy()
             if self._alpha_in.HasValue(context) else np.full(3 * self.K, np.nan))
        ego = np.asarray(self._ego_in.Eval(context), float).reshape(self.N + 1, 5).copy()
        nv = self._nv(self._nv_in.Eval(context))
        for arr in (a, ego, nv):
            arr.flags.writeable = False
        new = _Log(r.t + (float(context.get_time()),), r.alpha + (a,), r.ego_prev + (ego,),
                   r.nv_prev + (nv,))
        state.get_mutable_abstract_state(self._state).set_value(new)

    def assemble(self, context, ego_plan_now: np.ndarray, nv_plan_now: np.ndarray
                 ) -> RecordedPlans:
        """The per-step plans; ``*_plan_now``: the controller's plan outputs at the end of the
        run (the plans of the last step)."""
        r = context.get_abstract_state(self._state).get_value()
        n, n1 = len(r.t), self.N + 1
        if n == 0:
            return RecordedPlans(np.zeros(0), np.zeros((0, self.K, 3)), np.zeros((0, n1, 5)),
                                 np.zeros((0, self.K, n1, 3)))
        ego = np.array(r.ego_prev[1:] + (np.asarray(ego_plan_now, float).reshape(n1, 5),))
        nv = np.array(r.nv_prev[1:] + (self._nv(nv_plan_now),))
        return RecordedPlans(np.array(r.t), np.array(r.alpha).reshape(n, self.K, 3), ego, nv)

    def _nv(self, flat) -> np.ndarray:
        """The NV plan port as (K, N+1, 3)."""
        return np.asarray(flat, float).reshape(self.K, self.N + 1, 3).copy()
