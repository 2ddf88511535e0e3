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

from ..formulations.nv_qcqp import STATUS_FALLBACK, STATUS_OPTIMAL, STATUS_SOFT_KEEPOUT, NvQcqp
from ..params import NvMpcParams, Scenario, VehicleParams
from ._naming import default_name

#: ``nv_status[0]`` codes.
NV_STATUS_OPTIMAL = 0
NV_STATUS_SOFT_KEEPOUT = 1
NV_STATUS_FALLBACK = 2
# The package's status convention: the code at nv_status[0] is the index into STATUS_NAMES.
STATUS_NAMES = (STATUS_OPTIMAL, STATUS_SOFT_KEEPOUT, STATUS_FALLBACK)
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}
#: Named view of the ``nv_status`` output / state: [code, solve time s, keep-out active 0/1].
NvStatus = namedview("NvStatus", ("code", "solve_time_s", "keepout_active"))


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
    [initialised 0/1, s_ref0 [m], u_plan(0..T-1) [m/s^2]], named by :attr:`Plan`).
    ``nv_status`` is named by ``NvStatus``.
    """

    def __init__(self, vehicle: VehicleParams, nv_mpc: NvMpcParams, nv_v_ref_m_s: float,
                 nv_lane: float, dt_s: float, *, q, solver: str = "auto", leader: bool = False,
                 name: str | None = None) -> None:
        super().__init__()
        self.set_name(name or default_name("nv_controller"))
        self._dt = float(dt_s)
        self._v_ref = float(nv_v_ref_m_s)
        self._qcqp = NvQcqp(vehicle, nv_mpc, self._v_ref, 0.0, nv_lane, q=q, solver=solver,
                            leader=leader)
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
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareStateOutputPort("u", self._u_index)
        self.DeclareStateOutputPort("nv_status", self._status_index)

    @classmethod
    def from_scenario(cls, scenario: Scenario, nv: int = 0, **kwargs) -> "NvQcqpController":
        """The controller of NV ``nv`` (0 = NV 1) of a Scenario: ``vehicle``, ``nv_mpc``, the
        NV's weights, reference speed and lane (``scenario.nvs[nv]``), ``dt_s``, and a
        ``leader_state`` input if it follows another NV (``scenario.nv_leaders()``); default
        name ``nv_controller_<nv+1>``."""
        spec = scenario.nvs[nv]
        kwargs.setdefault("leader", scenario.nv_leaders()[nv] >= 0)
        kwargs.setdefault("name", f"nv_controller_{nv + 1}")
        return cls(scenario.vehicle, scenario.nv_mpc, spec.v_ref, spec.lane, scenario.dt_s,
                   q=spec.q, **kwargs)

    @property
    def qcqp(self) -> NvQcqp:
        """The formulation this system solves (for inspection and tests)."""
        return self._qcqp

    def _update(self, context, state) -> None:
        t = context.get_time()
        x_nv = np.asarray(self._nv_port.Eval(context), dtype=float)
        ego = np.asarray(self._ego_port.Eval(context), dtype=float)
        plan = state.get_mutable_discrete_state(self._plan_index)
        values = plan.get_value().copy()
        p = self.Plan(values)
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
        sol = self._qcqp.solve(x_nv, t, ego, u_guess=u_guess,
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
