"""The simulated NV's controller: the QCQP of :mod:`aimpc_drake.formulations.nv_qcqp` as a discrete LeafSystem.

Ports
    inputs  ``nv_state`` (3: s [m], v [m/s], a [m/s^2]) and ``ego_state`` (5: s, v, a, l [lane],
            r_l [lane/s]); the NV sees the ego only through ``ego_state``.
    outputs ``u`` (1: held acceleration command [m/s^2]) and ``nv_status`` (3: status code,
            solve time [s], keep-out active 0/1), both computed from state only: no direct
            feedthrough, no solve in an output.

One periodic unrestricted update every ``dt`` (offset 0) solves the QCQP and stores the command,
the statistics and the plan (the next warm start) in discrete state.  Before the first update
(e.g. when outputs are evaluated at t = 0 before the simulator has advanced) ``u`` is 0.0 and
``nv_status`` is ``[0, 0, 0]``.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, LeafSystem

import time

from ..formulations.nv_qcqp import STATUS_FALLBACK, STATUS_OPTIMAL, STATUS_SOFT_KEEPOUT, NvQcqp
from ..params import NvDriverParams, NvMpcParams, NvSwitch, RoadParams, Scenario, VehicleParams
from ..policy.switching import q_after, s_ref0_after, switch_due, v_ref_after
from ._naming import default_name
from ._nv_driver import NV_STATUS_BAD_INPUT, NV_STATUS_RULE
from .nv_idm import rule_command

#: ``nv_status[0]`` codes.
NV_STATUS_OPTIMAL = 0
NV_STATUS_SOFT_KEEPOUT = 1
NV_STATUS_FALLBACK = 2
# The package's status convention: the code at nv_status[0] is the index into STATUS_NAMES.
STATUS_NAMES = (STATUS_OPTIMAL, STATUS_SOFT_KEEPOUT, STATUS_FALLBACK)
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}
#: Named view of the ``nv_status`` output / state: [code, solve time s, keep-out active 0/1].
NvStatus = namedview("NvStatus", ("code", "solve_time_s", "keepout_active"))
#: Named view of the ``nv_nature`` output / state: the nature the NV drives with now (its true
#: QCQP weights, NaN for a rule driver; its reference speed m/s), and whether and when
#: (s, NaN before) it switched (:class:`~aimpc_drake.params.NvSwitch`).
NvNature = namedview("NvNature", ("q_s", "q_v", "q_a", "v_ref_m_s", "switched", "t_switch_s"))


def plan_view(T: int):
    """Named view of the controller's ``plan`` state (2 + T): initialised 0/1, the reference
    origin s_ref0 [m] and the planned inputs u_0..u_{T-1} [m/s^2]."""
    return namedview("NvQcqpPlan", ("initialised", "s_ref0_m") + tuple(f"u_{k}" for k in range(T)))


assert (STATUS_CODES[STATUS_OPTIMAL], STATUS_CODES[STATUS_SOFT_KEEPOUT],
        STATUS_CODES[STATUS_FALLBACK]) == (NV_STATUS_OPTIMAL, NV_STATUS_SOFT_KEEPOUT,
                                           NV_STATUS_FALLBACK)


class NvQcqpController(LeafSystem):
    """Discrete NV controller (period ``dt_s``) solving the NV's QCQP.

    Args:
        vehicle, nv_mpc: the NV's model and MPC; nv_v_ref_m_s: its reference speed [m/s];
            nv_lane: its lane [lane units]; dt_s: period [s]; q: its true weights (q_s, q_v,
            q_a).
        solver: QCQP solver choice passed to :class:`~aimpc_drake.formulations.nv_qcqp.NvQcqp`.
        name: the system's name (unique in a diagram).  From a Scenario: :meth:`from_scenario`.

    Input ports: ``nv_state`` (3: s m, v m/s, a m/s^2), ``ego_state`` (5: s, v, a, l, r_l),
    and with ``leader=True`` ``leader_state`` (3: the leader NV's s, v, a; K NVs).
    Output ports: ``u`` (1: acceleration command m/s^2, held), ``nv_status`` (3: [code, ...],
    code in ``STATUS_CODES``).

    The reference origin is taken at the first update at time ``t1`` with NV position ``s1``:
    ``s_ref0 = s1 - v_ref t1``, so that ``s_ref(t1) = s1`` (``s_ref0 = s1`` when ``t1 = 0``).

    Discrete state groups: ``u`` (1), ``status`` (3, named by ``NvStatus``), ``plan`` (2 + T:
    [initialised 0/1, s_ref0 [m], u_plan(0..T-1) [m/s^2]], named by :attr:`Plan`), ``nature``
    (6, named by ``NvNature``, also the output ``nv_nature``).  ``nv_status`` is named by
    ``NvStatus``.

    A switch (``switch``, :class:`~aimpc_drake.params.NvSwitch`) is checked at every update by
    :func:`~aimpc_drake.policy.switching.switch_due`; from the first update at which it holds
    the controller solves the QCQP of the new weights and reference speed (the reference
    position stays continuous), or, with ``switch.model``, drives by that rule driver
    (:func:`~aimpc_drake.systems.nv_idm.rule_command`, parameters ``switch.driver_after(
    nv_driver)``).  With a model switch the update period is ``nv_driver.period_s`` (the rule
    driver's) and the QCQP is solved only at the multiples of ``dt_s`` (its own period) before
    the switch.  Whether and when it switched is in the ``nature`` state, not in the system.
    """

    def __init__(self, vehicle: VehicleParams, nv_mpc: NvMpcParams, nv_v_ref_m_s: float,
                 nv_lane: float, dt_s: float, *, q, solver: str = "auto", leader: bool = False,
                 switch: NvSwitch | None = None, road: RoadParams | None = None,
                 nv_driver: NvDriverParams | None = None,
                 name: str | None = None) -> None:
        super().__init__()
        self.set_name(name or default_name("nv_controller"))
        self._dt = float(dt_s)
        self._v_ref = float(nv_v_ref_m_s)
        self._qcqp = NvQcqp(vehicle, nv_mpc, self._v_ref, 0.0, nv_lane, q=q, solver=solver,
                            leader=leader)
        self._vehicle, self._road = vehicle, road or RoadParams()
        self._switch = switch
        self._q0 = tuple(float(x) for x in q)
        self._qcqp_after, self._rule_after, period = self._qcqp, None, self._dt
        if switch is not None:
            if switch.model is not None:
                after = switch.driver_after(nv_driver or NvDriverParams())
                self._rule_after = (after, v_ref_after(switch, self._v_ref),
                                    after.model == "aggressive")
                period = after.period_s
                ratio = self._dt / period
                if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                    raise ValueError(f"nv_driver.period_s = {period:g} s must divide dt = "
                                     f"{self._dt:g} s for a switch to model {switch.model}")
            elif switch.q is not None or switch.v_ref_m_s is not None:
                self._qcqp_after = NvQcqp(vehicle, nv_mpc, v_ref_after(switch, self._v_ref),
                                          0.0, nv_lane, q=q_after(switch, q), solver=solver,
                                          leader=leader)
        self._period = period
        self._T = nv_mpc.T
        self.Plan = plan_view(self._T)
        self._nv_port = self.DeclareVectorInputPort("nv_state", BasicVector(3))
        self._ego_port = self.DeclareVectorInputPort("ego_state", BasicVector(5))
        # A follower NV (K NVs): its leader's state; the QCQP keeps L + follow_gap behind it.
        self._leader_port = (self.DeclareVectorInputPort("leader_state", BasicVector(3))
                             if leader else None)
        self._u_index = self.DeclareDiscreteState(np.zeros(1))
        self._status_index = self.DeclareDiscreteState(np.zeros(3))
        self._plan_index = self.DeclareDiscreteState(np.zeros(2 + self._T))
        self._nature_index = self.DeclareDiscreteState(
            np.array([*self._q0, self._v_ref, 0.0, np.nan]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("u", self._u_index)
        self.DeclareStateOutputPort("nv_status", self._status_index)
        self.DeclareStateOutputPort("nv_nature", self._nature_index)

    @classmethod
    def from_scenario(cls, scenario: Scenario, nv: int = 0, **kwargs) -> "NvQcqpController":
        """The controller of NV ``nv`` (0 = NV 1) of a Scenario: ``vehicle``, ``nv_mpc``, the
        NV's weights, reference speed and lane (``scenario.nvs[nv]``), ``dt_s``, and a
        ``leader_state`` input if it follows another NV (``scenario.nv_leaders()``); default
        name ``nv_controller_<nv+1>``."""
        spec = scenario.nvs[nv]
        kwargs.setdefault("leader", scenario.nv_leaders()[nv] >= 0)
        kwargs.setdefault("name", f"nv_controller_{nv + 1}")
        kwargs.setdefault("switch", spec.switch)
        kwargs.setdefault("road", scenario.road)
        kwargs.setdefault("nv_driver", scenario.nv_driver)
        return cls(scenario.vehicle, scenario.nv_mpc, spec.v_ref, spec.lane, scenario.dt_s,
                   q=spec.q, **kwargs)

    @property
    def period_s(self) -> float:
        """The update period [s]: the command ``u`` changes only at its multiples."""
        return self._period

    @property
    def switch(self) -> NvSwitch | None:
        """The NV's change of nature during the run (None: none)."""
        return self._switch

    @property
    def qcqp(self) -> NvQcqp:
        """The formulation this system solves (for inspection and tests)."""
        return self._qcqp

    def set_weights(self, context, q) -> None:
        """Set the NV's true weights (q_s, q_v, q_a) for the run in ``context`` (this system's
        context or the diagram's), like an initial state: they are the first three entries of
        the ``nature`` state, which the updates solve with.  So one diagram runs NVs of any
        nature without a rebuild.  Refused for an NV with a switch, whose weights after the
        switch were derived from the constructed ones (one-line ``ValueError``)."""
        if self._switch is not None:
            raise ValueError("a switching NV's weights are fixed when its controller is built "
                             "(its weights after the switch derive from them)")
        q = tuple(float(w) for w in q)
        if len(q) != 3 or not all(np.isfinite(w) and w >= 0 for w in q):
            raise ValueError(f"q = {q!r} must be three finite weights >= 0")
        ctx = self.GetMyMutableContextFromRoot(context)
        nature = ctx.get_mutable_discrete_state(self._nature_index)
        values = nature.get_value().copy()
        values[:3] = q
        nature.set_value(values)

    def _update(self, context, state) -> None:
        t = context.get_time()
        x_nv = np.asarray(self._nv_port.Eval(context), dtype=float)
        ego = np.asarray(self._ego_port.Eval(context), dtype=float)
        plan = state.get_mutable_discrete_state(self._plan_index)
        values = plan.get_value().copy()
        p = self.Plan(values)
        qcqp = self._qcqp
        if self._switch is None:
            # The run's weights are the nature state's (set_weights); the formulation takes
            # them when they differ from the ones it holds.
            q = tuple(float(w) for w in context.get_discrete_state(self._nature_index)
                      .get_value()[:3])
            if q != qcqp.q:
                qcqp.set_weights(q)
        if self._switch is not None:
            nature_state = state.get_mutable_discrete_state(self._nature_index)
            nature = NvNature(nature_state.get_value().copy())
            if nature.switched == 0.0 and switch_due(self._switch, t, x_nv, ego,
                                                     self._vehicle, self._road):
                nature.switched, nature.t_switch_s = 1.0, t
                if self._rule_after is not None:
                    nature.q_s = nature.q_v = nature.q_a = np.nan
                    nature.v_ref_m_s = self._rule_after[1]
                else:
                    nature.q_s, nature.q_v, nature.q_a = self._qcqp_after.q
                    nature.v_ref_m_s = self._qcqp_after.v_ref
                    if p.initialised == 1.0:   # the reference position stays continuous
                        p.s_ref0_m = s_ref0_after(float(p.s_ref0_m), self._v_ref,
                                                  self._qcqp_after.v_ref, t)
                nature_state.set_value(nature[:])
            if nature.switched == 1.0:
                if self._rule_after is not None:
                    self._rule_update(state, t, x_nv, ego)
                    return
                qcqp = self._qcqp_after
            elif self._period < self._dt and abs(t / self._dt - round(t / self._dt)) > 1e-6:
                return   # the QCQP's own period: between its samples the command is held
        if p.initialised == 0.0:
            # First update: fix the reference origin (retried while the measurement is NaN).
            s_ref0 = float(x_nv[0] - self._v_ref * t)
            u_guess = np.zeros(self._T)
            if np.isfinite(s_ref0):
                p.initialised, p.s_ref0_m = 1.0, s_ref0
        else:
            s_ref0 = float(p.s_ref0_m)
            u_prev = values[2:]
            u_guess = np.append(u_prev[1:], u_prev[-1])  # shift by one step
        leader = (np.asarray(self._leader_port.Eval(context), dtype=float)
                  if self._leader_port is not None else None)
        if p.initialised == 0.0 and qcqp is not self._qcqp:
            s_ref0 = float(x_nv[0] - qcqp.v_ref * t)   # first update after a switch at once
        sol = qcqp.solve(x_nv, t, ego, u_guess=u_guess,
                               s_ref0=s_ref0 if np.isfinite(s_ref0) else 0.0,
                               leader_state0=leader)
        if np.all(np.isfinite(sol.u)):
            values[2:] = sol.u
        plan.set_value(values)
        state.get_mutable_discrete_state(self._u_index).set_value([sol.u0])
        status = NvStatus(np.zeros(3))
        status.code, status.solve_time_s = STATUS_CODES[sol.status], sol.solve_time_s
        status.keepout_active = float(sol.keepout_active)
        state.get_mutable_discrete_state(self._status_index).set_value(status[:])

    def _rule_update(self, state, t: float, x_nv: np.ndarray, ego: np.ndarray) -> None:
        """One update of the rule driver the NV switched to (non-finite input: hold)."""
        t0 = time.perf_counter()
        status = NvStatus(np.zeros(3))
        if np.all(np.isfinite(x_nv)) and np.all(np.isfinite(ego)):
            p, v0, aggressive = self._rule_after
            u, reacting = rule_command(self._vehicle, self._road, p, v0, aggressive, x_nv, ego)
            status.code, status.keepout_active = NV_STATUS_RULE, float(reacting)
            state.get_mutable_discrete_state(self._u_index).set_value([u])
        else:
            status.code = NV_STATUS_BAD_INPUT
        status.solve_time_s = time.perf_counter() - t0
        state.get_mutable_discrete_state(self._status_index).set_value(status[:])
