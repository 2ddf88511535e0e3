"""The ego's MPC as a discrete Drake system: `AimpcController`.

One periodic unrestricted update per sampling period solves the joint MIQP through the solver seam
and stores the command, the plan (the next warm start) and the solver statistics in abstract state;
every output is computed from that state, so the diagram has no algebraic loop and exactly one
solve per period.

Modes: ``"joint"`` (aiMPC when ``alpha`` is connected to the estimator; the non-adaptive baseline
when it is left unconnected, which means alpha = (1/3, 1/3, 1/3)), ``"cv"`` and ``"ca"``
(non-interactive baselines: the NV's future is extrapolated, not optimised).

Fallback ladder when a step's solve gives no usable point (infeasible, failed, time limit without
incumbent) or the inputs are not finite:
  1. ``shifted``: the previous plan shifted one step, if it is still feasible for the new state
     (its inputs re-simulated from the measured states and every constraint checked to 1e-6);
  2. ``safe_stop``: keep (or return to) the current lane (the nearest of 0/1 to l) and brake at
     u_min until stopped.
Each step's status is recorded (see ``STATUS_NAMES``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from ..miqp import JointMiqp, Plan
from ..params import Scenario
from ..solvers import solve

STATUS_NAMES = ("optimal", "time_limit_incumbent", "fallback_shifted", "fallback_safe_stop",
                "bad_input")
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}


@dataclass(frozen=True)
class StepRecord:
    """What one controller step did."""

    t: float
    status: str
    backend: str
    solver_status: str
    solve_time_s: float
    nodes: int
    cost: float
    command: tuple[float, float]
    detail: str = ""


@dataclass(frozen=True)
class ControllerState:
    command: tuple[float, float] = (0.0, 0.0)  # (u_a, u_l) held until the next update
    plan: Plan | None = None
    record: StepRecord | None = None
    ego_s_ref0: float | None = None
    nv_s_ref0: float | None = None
    history: tuple = field(default=())  # all StepRecords so far (small: one per period)


class AimpcController(LeafSystem):
    """Joint-MIQP ego controller (paper eq. (1)).

    Input ports: ``ego_state`` (5), ``nv_state`` (3), ``alpha`` (3, optional: unconnected means the
    non-adaptive equal weights).  Output ports: ``command`` (2: u_a [m/s^2], u_l [lane]),
    ``ego_plan`` ((N+1)*5, row-major (N+1, 5)), ``nv_plan`` ((N+1)*3), ``solver_stats``
    (5: status code, solve time [s], nodes, cost, backend index in ``BACKENDS``) and
    ``step_record`` (abstract `StepRecord`).
    """

    def __init__(self, scenario: Scenario, mode: str = "joint", backend: str = "auto",
                 time_limit_s: float | None = None, warm_start: bool = True):
        super().__init__()
        self.set_name(f"ego_controller_{mode}")
        self.scenario = scenario
        self.mode = mode
        self.backend = backend
        self.time_limit_s = time_limit_s
        self.warm_start = warm_start
        self.miqp = JointMiqp(scenario.vehicle, scenario.road, scenario.ego_mpc,
                              scenario.nv_v_ref, mode)
        self._priority = self.miqp.branch_priority()
        N = self.N = scenario.ego_mpc.N
        dt = scenario.dt_s

        self._ego_in = self.DeclareVectorInputPort("ego_state", 5)
        self._nv_in = self.DeclareVectorInputPort("nv_state", 3)
        self._alpha_in = self.DeclareVectorInputPort("alpha", 3)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(ControllerState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt, 0.0, self._update)
        deps = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort("command", 2, self._calc_command,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("ego_plan", (N + 1) * 5, self._calc_ego_plan,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("nv_plan", (N + 1) * 3, self._calc_nv_plan,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("solver_stats", 5, self._calc_stats,
                                     prerequisites_of_calc=deps)
        self.DeclareAbstractOutputPort("step_record", lambda: AbstractValue.Make(
            StepRecord(0.0, "none", "none", "none", 0.0, 0, math.nan, (0.0, 0.0))),
            self._calc_record, prerequisites_of_calc=deps)

    # ------------------------------------------------------------------ helpers
    def _get(self, context) -> ControllerState:
        return context.get_abstract_state(self._state_index).get_value()

    def _alpha(self, context) -> np.ndarray:
        if self._alpha_in.HasValue(context):
            return np.asarray(self._alpha_in.Eval(context), float)
        return np.full(3, 1.0 / 3.0)

    def _safe_command(self, x_ego: np.ndarray) -> tuple[float, float]:
        v = float(x_ego[1]) if np.isfinite(x_ego[1]) else 1.0
        l = float(x_ego[3]) if np.isfinite(x_ego[3]) else 0.0
        u_a = self.scenario.vehicle.u_min_m_s2 if v > 0.05 else 0.0
        return (u_a, float(1 if l > 0.5 else 0))

    def _shifted_if_feasible(self, prev: Plan | None, x_ego, x_nv) -> Plan | None:
        """The previous plan's inputs shifted one step and re-simulated from the measured states;
        returned only if every constraint of the (already updated) program holds to 1e-6."""
        if prev is None or not (np.all(np.isfinite(x_ego)) and np.all(np.isfinite(x_nv))):
            return None
        m = self.miqp
        x = m.shifted_guess(prev)
        plan = m.unpack(x, prev.t0 + m.dt)
        xe = np.empty_like(plan.ego_states)
        xe[0] = x_ego
        for k in range(self.N):
            xe[k + 1] = m.models.Ad @ xe[k] + m.models.Bd @ plan.ego_inputs[k]
        xn = np.empty_like(plan.nv_states)
        xn[0] = x_nv
        if self.mode == "joint":
            for k in range(self.N):
                xn[k + 1] = m.models.Ad_nv @ xn[k] + m.models.Bd_nv[:, 0] * plan.nv_inputs[k]
        else:
            xn[1:] = m.extrapolate(x_nv, self.mode)
        sl = m._slices
        x[sl["xe"]] = xe.T.reshape(-1)
        x[sl["xn"]] = xn.T.reshape(-1)
        prog = m.prog
        if not prog.CheckSatisfied(prog.GetAllConstraints(), x, 1e-6):
            return None
        return m.unpack(x, plan.t0)

    # ------------------------------------------------------------------ update
    def _update(self, context, state) -> None:
        s = self._get(context)
        t = context.get_time()
        x_ego = np.asarray(self._ego_in.Eval(context), float)
        x_nv = np.asarray(self._nv_in.Eval(context), float)
        alpha = self._alpha(context)
        ego_s_ref0 = s.ego_s_ref0 if s.ego_s_ref0 is not None else float(x_ego[0])
        nv_s_ref0 = s.nv_s_ref0 if s.nv_s_ref0 is not None else float(x_nv[0])
        ul_applied = int(round(s.command[1]))
        plan, res, detail = None, None, ""

        finite = (np.all(np.isfinite(x_ego)) and np.all(np.isfinite(x_nv))
                  and np.all(np.isfinite(alpha)))
        if finite:
            try:
                self.miqp.update(t, x_ego, x_nv, ul_applied, alpha, ego_s_ref0, nv_s_ref0)
            except ValueError as exc:
                finite, detail = False, str(exc)
        else:
            detail = f"non-finite input: ego {x_ego}, nv {x_nv}, alpha {alpha}"
        if finite:
            guess = (self.miqp.shifted_guess(s.plan)
                     if (self.warm_start and s.plan is not None) else None)
            res = solve(self.miqp.prog, backend=self.backend, time_limit_s=self.time_limit_s,
                        initial_guess=guess, branch_priority=self._priority)
            if res.is_success():
                plan = self.miqp.unpack(res.get_x_val(), t)
                status = "optimal" if res.status == "optimal" else "time_limit_incumbent"
        if plan is None:
            plan = self._shifted_if_feasible(s.plan, x_ego, x_nv) if finite else None
            if plan is not None:
                status = "fallback_shifted"
            else:
                status = "fallback_safe_stop" if finite else "bad_input"
        if plan is not None:
            command = (float(plan.ego_inputs[0, 0]), float(plan.ego_inputs[0, 1]))
        else:
            command = self._safe_command(x_ego)
        if res is not None and not detail:
            detail = res.detail
        record = StepRecord(
            t=t, status=status,
            backend=res.backend if res is not None else "none",
            solver_status=res.status if res is not None else "not_solved",
            solve_time_s=res.solve_time_s if res is not None else 0.0,
            nodes=int(res.nodes) if res is not None else 0,
            cost=float(res.get_optimal_cost()) if (res is not None and res.is_success())
            else math.nan,
            command=command, detail=detail)
        new = ControllerState(command=command, plan=plan if plan is not None else None,
                              record=record, ego_s_ref0=ego_s_ref0, nv_s_ref0=nv_s_ref0,
                              history=s.history + (record,))
        state.get_mutable_abstract_state(self._state_index).set_value(new)

    # ------------------------------------------------------------------ outputs
    def _calc_command(self, context, output: BasicVector) -> None:
        output.SetFromVector(np.asarray(self._get(context).command))

    def _plan_or_hold(self, context, which: str) -> np.ndarray:
        s = self._get(context)
        n = 5 if which == "ego" else 3
        if s.plan is None:
            return np.full((self.N + 1) * n, np.nan)
        arr = s.plan.ego_states if which == "ego" else s.plan.nv_states
        return arr.reshape(-1)

    def _calc_ego_plan(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._plan_or_hold(context, "ego"))

    def _calc_nv_plan(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._plan_or_hold(context, "nv"))

    def _calc_stats(self, context, output: BasicVector) -> None:
        from ..solvers import BACKENDS
        r = self._get(context).record
        if r is None:
            output.SetFromVector(np.array([-1.0, 0.0, 0.0, math.nan, -1.0]))
            return
        b = BACKENDS.index(r.backend) if r.backend in BACKENDS else -1
        output.SetFromVector(np.array([STATUS_CODES[r.status], r.solve_time_s, r.nodes, r.cost,
                                       b], float))

    def _calc_record(self, context, output) -> None:
        r = self._get(context).record
        if r is not None:
            output.set_value(r)

    def history(self, context) -> tuple[StepRecord, ...]:
        """All step records so far (from the controller's state in ``context``)."""
        return self._get(context).history
