"""The ego's MPC as a discrete Drake system: `AimpcController`.

One periodic unrestricted update per sampling period solves the joint MIQP through the solver seam
and stores the command, the plan (the next warm start) and the solver statistics in abstract state;
every output is computed from that state, so the diagram has no algebraic loop and exactly one
solve per period.

Methods (:mod:`aimpc_drake.methods`): ``aimpc`` reads the NV weights from its ``alpha`` port
(the estimator's output; the port must be connected); ``nonadaptive``, ``oracle`` and
``fixed:QS,QV,QA`` take their weights as a constructor parameter and have no ``alpha`` port;
``cv`` and ``ca`` (non-interactive baselines: the NV's future is extrapolated, not optimised)
use no weights.

Fallback ladder when a step's solve gives no usable point (infeasible, error, an exception, no
result at all, time limit without incumbent, or a "successful" point whose first command is not
finite or not admissible):
  1. ``shifted``: the previous plan shifted one step, if it is still feasible for the new state
     (its inputs re-simulated from the measured states and every constraint checked to 1e-6);
  1b. ``soft_gap`` (only with ``ego_mpc.soft_gap_fallback``, off by default, and only after a
     *proven infeasible* MIQP): the same MIQP with the gap of the next 3 steps shrunk as little
     as works (``_soft_gap_plan``); the bodies still never touch;
  2. ``safe_stop``: keep (or return to) the current lane (the nearest of 0/1 to l), and
     * if the ego's body is in the NV's lane (l > l_in) and it is behind the NV, or the NV's
       state is unknown: brake as hard as admissible without reversing;
     * if it is in the NV's lane ahead of the NV: accelerate at the admissible maximum (braking in
       front of the NV is what would close the gap); once clear of the acceleration lane there
       is no ramp end to stop for, so always;
     * if it is on the acceleration-lane side (l <= l_in) but its lateral momentum will still
       carry its body into the NV's lane under that command (the peak of l over the next 3 s,
       exact lateral model): as in the NV's lane when the gap is closing (behind and faster, or
       ahead and slower), or when the NV is unknown; otherwise as below;
     * if it is on the acceleration-lane side (l <= l_in, so it cannot touch the NV): brake just
       enough to stop before the end of the acceleration lane (20 % margin on the deceleration,
       the lag's distance v tau and 2 m off the distance; never accelerate), instead of an
       emergency stop that only adds jerk -- verified by `policy.fallback.ramp_stop_command`:
       if that gentle command would leave no stop before the end (exact model), the gentlest
       one that does (the MIQP's way-out rows guarantee one exists, docs/safety.md).
Non-finite inputs: a non-finite NV observation with a previous plan is replaced by the NV state that
plan predicted for now (status ``predicted_nv``, the ladder as above on that stand-in; a safe stop
is still reported as ``fallback_safe_stop``), for at most ``MAX_PREDICTED_STEPS`` steps in a row;
any other non-finite input (ego state, alpha, or an NV observation with no plan to predict it)
gives a safe stop with status ``bad_input``.  An observation the fault schedule marks as stale
(``obs_hold``, see :mod:`aimpc_drake.faults`) is treated like a missing one.  Nothing
non-finite ever reaches the solver or the command.

Each step's status is recorded (see ``STATUS_NAMES``), with the solver's own status, and the faults
injected at that step (``StepRecord.faults``, see :mod:`aimpc_drake.faults`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from ..faults import OBS_KINDS, SOLVER_KINDS, FaultInjector
from ..formulations.joint_miqp import JointMiqp, MiqpUpdate, Plan
from ..methods import fixed_weights, method_weights, nv_prediction, parse_method
from ..models import ego_continuous, zoh
from ..params import EgoMpcParams, FaultParams, RoadParams, Scenario, VehicleParams
from ..policy.fallback import propagate, ramp_stop_command, stop_command, stopping_distance
from ..policy.references import first_reference
from ..solvers import BACKENDS, solve
from ..solvers.faulty import faulty_solve
from ..solvers.merge_bnb import StructuredMergeBnb
from ._naming import default_name

CMD_TOL = 1e-4  # [m/s^2] admissibility tolerance when vetting a solver's first command
MAX_PREDICTED_STEPS = 3  # dead reckoning on the plan's NV prediction for at most 1.2 s
LATERAL_LOOKAHEAD_S = 3.0  # [s] safe stop: how far ahead lateral momentum is followed (the
                           # lateral response settles in ~3 s at omega_n = 1.091 rad/s, zeta = 1)
LATERAL_GRID_S = 0.05      # [s] grid on which the lateral peak is found

STATUS_NAMES = ("optimal", "time_limit_incumbent", "fallback_shifted", "fallback_safe_stop",
                "bad_input", "predicted_nv", "fallback_soft_gap")
SOFT_GAP_STEPS = 3  # softened fallback: the gap may shrink in the first 3 steps (1.2 s) only
SOFT_GAP_LEVELS = (0.75, 0.5, 0.25, 0.0)  # fraction of the gap kept at step 1, tried in order
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}
#: Named view of the ``solver_stats`` output (and its log): ``SolverStats(v).solve_time_s``.
SolverStats = namedview("SolverStats", ("status_code", "solve_time_s", "nodes", "cost",
                                        "backend_index"))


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
    faults: tuple[str, ...] = ()   # fault kinds injected at this step (aimpc_drake.faults)
    miqp_update: MiqpUpdate | None = None  # what the step's MIQP was set to (None: not solved)
    # The NV states [s, v, a] the applied plan predicts at t, t + dt, ..., t + N dt ((N+1, 3)
    # as nested tuples); () when no plan was applied (safe stop, bad input).
    nv_plan: tuple = ()

    def __deepcopy__(self, memo):
        # Frozen, and every field is immutable (MiqpUpdate's arrays are read-only): Drake copies
        # abstract values on every update of the step-record log, so sharing keeps that O(1).
        return self


def _nested(a: np.ndarray):
    """An array as nested tuples (immutable, for a frozen record)."""
    return tuple(map(_nested, a)) if a.ndim > 1 else tuple(map(float, a))


NO_RECORD = StepRecord(0.0, "none", "none", "none", 0.0, 0, math.nan, (0.0, 0.0))  # before step 0


@dataclass(frozen=True)
class ControllerState:
    command: tuple[float, float] = (0.0, 0.0)  # (u_a, u_l) held until the next update
    plan: Plan | None = None
    record: StepRecord | None = None
    ego_s_ref0: float | None = None
    nv_s_ref0: tuple | None = None  # per NV, None until its first valid observation
    predicted_run: int = 0  # consecutive steps on a predicted NV state


class AimpcController(LeafSystem):
    """Joint-MIQP ego controller (paper eq. (1)), a discrete system of period ``ego_mpc.dt_s``.

    Parameters: ``vehicle`` (all cars), ``road``, ``ego_mpc``; ``nv_v_ref_m_s``: the K NVs'
    reference speeds as the ego assumes them [m/s] (a float: K = 1), with ``nv_lanes`` (1 right,
    2 left; default all 1), ``nv_leaders`` (index of each NV's leader in its lane, -1 none) and
    ``nv_follow_gap_m``; ``method``: the method's name as ``aimpc run --method`` takes it
    (:mod:`aimpc_drake.methods`); ``nv_weights`` (K, 3): the weights of a fixed-weight method
    (``oracle`` needs them; ``nonadaptive`` and ``fixed:`` take them from the name);
    ``backend`` / ``time_limit_s`` for the solver seam (None: ``ego_mpc.solve_time_limit_s``);
    ``solver_faults`` (only its ``solver_*`` kinds, for robustness studies); ``name`` (unique
    in a diagram; default ``ego_controller``).  From a Scenario: :meth:`from_scenario`.

    Input ports:
        ego_state (5): [s m, v m/s, a m/s^2, l lane, r_l lane/s].
        nv_state (3K): the NVs as observed, [s m, v m/s, a m/s^2] each (NaN: missing).
        alpha (3K, method ``aimpc`` only, required): NV weights (alpha_s, alpha_v, alpha_a)
            each, from the estimators.
        obs_faults (3K): flags (noise, drop, hold) of each NV's observation at this step, from
            ``NvObservationFaults``; a held observation is treated as missing; unconnected: none.
    Output ports (all from state: no direct feedthrough, one solve per period):
        command (2): [u_a m/s^2, u_l lane command 0/1], held until the next update.
        ego_plan ((N+1)*5), nv_plan ((N+1)*3K): the plan's states, row-major (N+1, 5) and
            (K, N+1, 3).
        solver_stats (5, named by ``SolverStats``): [status code (index in ``STATUS_NAMES``;
            -1 before the first step),
            solve time s, nodes, cost, backend index in ``BACKENDS``].
        step_record (abstract ``StepRecord``): this step's record; log it (e.g.
            ``systems.record_logger``) for a history.
    """

    def __init__(self, vehicle: VehicleParams, road: RoadParams, ego_mpc: EgoMpcParams,
                 nv_v_ref_m_s, *, method: str = "aimpc", nv_weights=None,
                 backend: str = "auto",
                 time_limit_s: float | None = None, warm_start: bool = True,
                 solver_faults: FaultParams | None = None, nv_lanes=None, nv_leaders=None,
                 nv_follow_gap_m: float | None = None, name: str | None = None):
        super().__init__()
        self.set_name(name or default_name("ego_controller"))
        self.vehicle, self.road, self.ego_mpc = vehicle, road, ego_mpc
        self.nv_v_refs = np.atleast_1d(np.asarray(nv_v_ref_m_s, float)).copy()
        self.K = K = len(self.nv_v_refs)
        self.method = method
        self.mode = nv_prediction(method)  # the formulation's NV model: joint | cv | ca
        kind, _ = parse_method(method)
        self.adaptive = kind == "aimpc"
        # The weights of a fixed-weight method, (K, 3); None for aimpc (the port) and cv/ca.
        self.nv_weights = (None if self.adaptive or self.mode != "joint"
                           else method_weights(method, nv_weights, K))
        self.backend = backend
        # Per-step MIQP time limit: the caller's, else the scenario's default (never none: a
        # pathological solve must not look like a hang; see docs "Per-step time limit").
        self.time_limit_s = (float(time_limit_s) if time_limit_s is not None
                             else float(ego_mpc.solve_time_limit_s))
        self.warm_start = warm_start
        self.miqp = JointMiqp(vehicle, road, ego_mpc, tuple(self.nv_v_refs), self.mode,
                              nv_lanes=nv_lanes, nv_leaders=nv_leaders,
                              nv_follow_gap_m=nv_follow_gap_m)
        self.nv_lanes, self.nv_leaders = tuple(self.miqp.nv_lanes), tuple(self.miqp.nv_leaders)
        self._priority = self.miqp.branch_priority()
        self._merge_bnb = StructuredMergeBnb(self.miqp)  # handed to the seam per solve
        A, B = ego_continuous(vehicle)
        lat_A, lat_B = zoh(A[3:5, 3:5], B[3:5, 1:2], LATERAL_GRID_S)
        self._lat_A, self._lat_B = lat_A, lat_B[:, 0]
        self._lat_steps = int(round(LATERAL_LOOKAHEAD_S / LATERAL_GRID_S))
        N = self.N = ego_mpc.N
        dt = ego_mpc.dt_s

        self._ego_in = self.DeclareVectorInputPort("ego_state", 5)
        self._nv_in = self.DeclareVectorInputPort("nv_state", 3 * K)
        self._alpha_in = (self.DeclareVectorInputPort("alpha", 3 * K) if self.adaptive
                          else None)
        self._obs_faults_in = self.DeclareVectorInputPort("obs_faults", len(OBS_KINDS) * K)
        self._injector = (FaultInjector(solver_faults, dt)
                          if solver_faults is not None
                          and any(solver_faults.rate(k) > 0 for k in SOLVER_KINDS) else None)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(ControllerState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt, 0.0, self._update)
        deps = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort("command", 2, self._calc_command,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("ego_plan", (N + 1) * 5, self._calc_ego_plan,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("nv_plan", (N + 1) * 3 * K, self._calc_nv_plan,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("solver_stats", 5, self._calc_stats,
                                     prerequisites_of_calc=deps)
        self.DeclareAbstractOutputPort("step_record", lambda: AbstractValue.Make(NO_RECORD),
                                       self._calc_record, prerequisites_of_calc=deps)

    @classmethod
    def from_scenario(cls, scenario: Scenario, **kwargs) -> "AimpcController":
        """The controller for a :class:`~aimpc_drake.params.Scenario`: its ``vehicle``,
        ``road``, ``ego_mpc``, every NV's reference speed, lane and leader (``nvs``),
        ``nv_mpc.follow_gap_m``, the ``solver_*`` kinds of ``faults`` and, for a fixed-weight
        method, its weights (``oracle``: each NV's true ``q``; :func:`methods.fixed_weights`);
        keyword arguments as for the constructor."""
        kwargs.setdefault("solver_faults", scenario.faults)
        method = kwargs.setdefault("method", "aimpc")
        if "nv_weights" not in kwargs:
            kwargs["nv_weights"] = fixed_weights(method, scenario)
        return cls(scenario.vehicle, scenario.road, scenario.ego_mpc,
                   tuple(n.v_ref for n in scenario.nvs),
                   nv_lanes=tuple(n.lane for n in scenario.nvs),
                   nv_leaders=scenario.nv_leaders(),
                   nv_follow_gap_m=scenario.nv_mpc.follow_gap_m, **kwargs)

    # ------------------------------------------------------------------ helpers
    def _get(self, context) -> ControllerState:
        return context.get_abstract_state(self._state_index).get_value()

    def _alpha(self, context) -> np.ndarray:
        """The NV weights, (K, 3): the ``alpha`` port (aimpc), the method's fixed weights, or
        equal weights where the NV model uses none (cv, ca)."""
        if self._alpha_in is None:
            w = self.nv_weights if self.nv_weights is not None else np.full((self.K, 3), 1 / 3)
            return np.array(w, float)
        if not self._alpha_in.HasValue(context):
            raise RuntimeError(f"{self.get_name()}: method {self.method!r} reads the NV weights "
                               "from its 'alpha' port, which is not connected (connect an "
                               "NvWeightEstimator's 'alpha', or use a fixed-weight method)")
        return np.asarray(self._alpha_in.Eval(context), float).reshape(self.K, 3).copy()

    def _x_nv(self, context) -> np.ndarray:
        """The NVs as observed, (K, 3)."""
        return np.asarray(self._nv_in.Eval(context), float).reshape(self.K, 3).copy()

    @staticmethod
    def _nv_args(x_nv: np.ndarray, alpha: np.ndarray, nv_s_ref0) -> dict:
        """The NV arguments of ``JointMiqp.update``: (K, 3), (K, 3), (K,)."""
        return dict(x_nv=x_nv, alpha=alpha, nv_s_ref0=np.asarray(nv_s_ref0, float))

    def _nearest_nv(self, x_ego: np.ndarray, x_nv: np.ndarray | None) -> np.ndarray | None:
        """The NV the safe stop reacts to: the right-lane NV nearest to the ego along the road
        (None if any right-lane NV is unknown; the left lane is never entered).  Without a
        right-lane NV, a stand-in far behind (nothing to brake for)."""
        if x_nv is None:
            return None
        right = [i for i, lane in enumerate(self.nv_lanes) if lane == self.road.nv_lane]
        if not right:
            return np.array([float(x_ego[0]) - 1e6, 0.0, 0.0])
        xs = np.asarray(x_nv, float)[right]
        if not np.all(np.isfinite(xs)):
            return None
        return xs[int(np.argmin(np.abs(xs[:, 0] - float(x_ego[0]))))]

    def _safe_command(self, x_ego: np.ndarray, x_nv: np.ndarray | None = None
                      ) -> tuple[float, float]:
        """The last rung of the fallback ladder (see the module docstring)."""
        veh = self.vehicle
        if not np.all(np.isfinite(x_ego[:4])):
            # Own state unknown: brake at u_min (the safest guess while moving).
            return (veh.u_min_m_s2, float(1 if np.isfinite(x_ego[3]) and x_ego[3] > 0.5 else 0))
        s, v, a, l = (float(x) for x in x_ego[:4])
        lane = float(1 if l > 0.5 else 0)
        hard_stop = self._stop_command(v, a)
        nv_known = x_nv is not None and np.all(np.isfinite(x_nv))
        if l > self.miqp.l_in:
            if nv_known and s > float(x_nv[0]):
                return self._ahead_in_band(x_ego, lane, hard_stop, float(x_nv[0]))
            return (hard_stop, lane)
        # Lateral momentum: a car on the acceleration-lane side but moving left can still put its
        # body into the NV's lane before the return command takes effect.  Then, if the gap to
        # the NV is closing, act as in its lane; if the NV is pulling away, the gentle stop below.
        entering = (not math.isfinite(float(x_ego[4]))
                    or self._lateral_peak(l, float(x_ego[4]), lane) > self.miqp.l_in)
        if entering:
            if not nv_known:
                return (hard_stop, lane)
            s_n, v_n = float(x_nv[0]), float(x_nv[1])
            if s <= s_n and v > v_n:   # behind and closing: brake hard
                return (hard_stop, lane)
            if s > s_n and v_n > v:    # ahead and the NV closing from behind: speed away
                return self._ahead_in_band(x_ego, lane, hard_stop, s_n)
            if s > s_n:                # ahead of a slower NV: braking would still close the gap
                commit = self._commit_ahead(x_ego, s_n)
                if commit is not None:
                    return commit
        # Acceleration-lane side: no contact with the NV possible; stop before the ramp end.
        return self._ramp_stop(s, v, a, lane, hard_stop)

    def _ramp_stop(self, s: float, v: float, a: float, lane: float,
                   hard_stop: float) -> tuple[float, float]:
        """Stop before the ramp end, gently if a verified gentle stop exists
        (policy.fallback.ramp_stop_command), with the MIQP's margin if possible, else at the end
        itself, else the hard stop."""
        for limit in (self.miqp.s_stop, self.miqp.s_end):
            u, kept = ramp_stop_command(s, v, a, limit, self.vehicle, self.ego_mpc.dt_s)
            if kept:
                return (u, lane)
        return (hard_stop, lane)

    def _commit_ahead(self, x_ego, s_n: float) -> tuple[float, float] | None:
        """Commit to the merge ahead of the NV: (u_max, lane command 1), if the ego's body is
        wholly ahead of the NV's (s - s_n > L) and, so held, the ego is clear of the
        acceleration lane before its front reaches the end (exact models); else None.  Holding
        it keeps this true at the next step: a smaller u (u_max falls with v) only reaches the
        end later, and the lateral motion does not depend on u."""
        s, v, a, l, r = (float(x) for x in x_ego[:5])
        u = self.vehicle.u_max(v)
        if s - s_n > self.vehicle.length_m and self.miqp.clear_before_end(s, v, a, l, r, 1.0, u):
            return (u, 1.0)
        return None

    def _ahead_in_band(self, x_ego, lane: float, hard_stop: float,
                       s_n: float) -> tuple[float, float]:
        """Ahead of the NV with the body in (or entering) its lane: speed away (braking would
        close the gap) -- but only if the ego is then clear of the acceleration lane before its
        front reaches the end (exact lateral model, the lane command held, the admissible
        maximum held), or if after one period of it the hard stop still ends before the end, or
        if committing to the merge (lane command 1) clears before the end; otherwise the ramp
        end comes first: the verified ramp stop (issue 9: a safe stop after a timed-out solve
        ran off the end at 24.7 m/s accelerating here)."""
        veh = self.vehicle
        s, v, a, l, r = (float(x) for x in x_ego[:5])
        u = veh.u_max(v)
        if l >= self.miqp.l_clear and lane == 1.0:
            # Already clear of the acceleration lane: no ramp end to stop for (a hard stop here
            # put a merged ego in front of a faster NV: a rear-end collision in the time-gap
            # study, scenario 7 at time_gap_s = 0.3).
            return (u, lane)
        if self.miqp.clear_before_end(s, v, a, l, r, lane, u):
            return (u, lane)
        # Or: after one period at u the hard stop still ends before the end (the way out is
        # kept for the next step, which decides again).
        s1, v1, a1 = propagate(s, v, a, u, self.ego_mpc.dt_s, veh.tau_s)
        if s1 + stopping_distance(max(float(v1), 0.0), float(a1), veh,
                                  self.ego_mpc.dt_s) <= self.miqp.s_stop:
            return (u, lane)
        # Or: commit to the merge ahead (lane command 1).  Returning (l < 0.5) while no stop
        # before the end is left meant braking for the ramp end half in the NV's lane, in front
        # of it: the NV rear-ended the ego (sweep s0-951) or its bumper overlapped the ego's
        # body (random study 369, 514).
        commit = self._commit_ahead(x_ego, s_n) if lane == 0.0 else None
        if commit is not None:
            return commit
        return self._ramp_stop(s, v, a, lane, hard_stop)

    def _lateral_peak(self, l0: float, r0: float, cmd: float) -> float:
        """Largest l over the next ``LATERAL_LOOKAHEAD_S`` under a held lane command, from the
        exact lateral model on a 0.05 s grid."""
        x = np.array([l0, r0])
        peak = l0
        for _ in range(self._lat_steps):
            x = self._lat_A @ x + self._lat_B * cmd
            peak = max(peak, float(x[0]))
        return peak

    def _stop_command(self, v0: float, a0: float) -> float:
        """The hardest admissible held command that never reverses (policy.fallback)."""
        return float(stop_command(v0, a0, self.vehicle, self.ego_mpc.dt_s))

    def _usable(self, res, x_ego) -> str:
        """Why a "successful" result cannot be applied ("" if it can): a finite point whose first
        command is admissible at the measured speed and a lane command in {0, 1}."""
        x = res.get_x_val()
        if not np.all(np.isfinite(x)):
            return "solver returned a non-finite point"
        plan = self.miqp.unpack(x, 0.0)
        u_a, u_l = plan.ego_inputs[0]
        veh = self.vehicle
        if not (veh.u_min_m_s2 - CMD_TOL <= u_a <= veh.u_max(float(x_ego[1])) + CMD_TOL):
            return f"solver's first command u_a = {u_a:.4g} is not admissible"
        if min(abs(u_l), abs(u_l - 1.0)) > 1e-6:
            return f"solver's lane command {u_l:.4g} is not 0 or 1"
        return ""

    def _obs_flags(self, context) -> np.ndarray:
        """Observation-fault flags on the ``obs_faults`` port at this step, (K, kinds) bool
        (from ``NvObservationFaults``, one per NV; unconnected: none)."""
        if not self._obs_faults_in.HasValue(context):
            return np.zeros((self.K, len(OBS_KINDS)), bool)
        return np.asarray(self._obs_faults_in.Eval(context), float).reshape(self.K, -1) > 0.5

    def _shifted_if_feasible(self, prev: Plan | None, x_ego, x_nv) -> Plan | None:
        """The previous plan's inputs shifted one step and re-simulated from the measured states;
        returned only if every constraint of the (already updated) program holds to 1e-6."""
        if prev is None or not (np.all(np.isfinite(x_ego)) and np.all(np.isfinite(x_nv))):
            return None
        x_nv = np.asarray(x_nv, float).reshape(self.K, 3)
        m = self.miqp
        x = m.shifted_guess(prev)
        plan = m.unpack(x, prev.t0 + m.dt)
        xe = np.empty_like(plan.ego_states)
        xe[0] = x_ego
        for k in range(self.N):
            xe[k + 1] = m.models.Ad @ xe[k] + m.models.Bd @ plan.ego_inputs[k]
        xn = np.empty_like(np.asarray(plan.nv_states, float))
        un = np.asarray(plan.nv_inputs, float).reshape(self.K, -1)
        for i in range(self.K):
            xn[i, 0] = x_nv[i]
            if self.mode == "joint":
                for k in range(self.N):
                    xn[i, k + 1] = m.models.Ad_nv @ xn[i, k] + m.models.Bd_nv[:, 0] * un[i, k]
            else:
                xn[i, 1:] = m.extrapolate(x_nv[i], self.mode)
        sl = m._slices
        x[sl["xe"]] = xe.T.reshape(-1)
        m.set_nv_states(x, xn)
        prog = m.prog
        if not prog.CheckSatisfied(prog.GetAllConstraints(), x, 1e-6):
            return None
        return m.unpack(x, plan.t0)

    def _soft_gap_plan(self, t, x_ego, x_nv, ul_applied, alpha, ego_s_ref0, nv_s_ref0, guess,
                       notes) -> Plan | None:
        """Rung 2 of the ladder, after a *proven infeasible* MIQP: the same MIQP with the gap of
        the first ``SOFT_GAP_STEPS`` steps shrunk, as little as works.  For theta in
        ``SOFT_GAP_LEVELS`` (0.75, 0.5, 0.25, 0) the spacing at step k is
        L + gap min(1, theta + (1 - theta) k / 4): a fraction theta of the gap is kept at the
        next step and the full gap is back from step 4 on.  The bodies never touch (spacing >= L).
        This is what makes the MIQP infeasible after a wrong prediction: the gap cannot be
        regained within a step or two.  The first theta that is feasible is used; None if none
        is, or if the structured search cannot prove one."""
        m = self.miqp
        L, gap = self.vehicle.length_m, self.ego_mpc.gap_m
        k = np.arange(1, self.N + 1)
        for theta in SOFT_GAP_LEVELS:
            spacing = L + gap * np.minimum(1.0, theta + (1 - theta) * k / (SOFT_GAP_STEPS + 1))
            try:
                upd = m.update(t, x_ego, ul_applied=ul_applied, ego_s_ref0=ego_s_ref0,
                               spacing_m=spacing, **self._nv_args(x_nv, alpha, nv_s_ref0))
            except ValueError as exc:
                notes.append(f"soft gap: {exc}")
                return None
            try:
                res = solve(m.prog, backend=self.backend, time_limit_s=self.time_limit_s,
                            initial_guess=guess, branch_priority=self._priority,
                            structured=self._merge_bnb.bound(upd))
            except Exception as exc:  # noqa: BLE001 - never crash mid-run
                notes.append(f"soft gap {theta}: solver raised {type(exc).__name__}: {exc}")
                return None
            if res is not None and res.is_success() and not self._usable(res, x_ego):
                notes.append(f"soft gap: {res.status}, {theta:g} of the gap kept at the next "
                             f"step (spacing {np.round(spacing[:4], 2)} m)")
                return m.unpack(res.get_x_val(), t)
            notes.append(f"soft gap {theta}: {getattr(res, 'status', 'no result')}")
        return None

    # ------------------------------------------------------------------ update
    def _update(self, context, state) -> None:
        s = self._get(context)
        t = context.get_time()
        x_ego = np.asarray(self._ego_in.Eval(context), float)
        x_nv = self._x_nv(context)        # (K, 3)
        alpha = self._alpha(context)      # (K, 3)
        ul_applied = int(round(s.command[1]))
        plan, res, detail, solver_status = None, None, "", "not_solved"
        update = None
        flags = self._obs_flags(context)  # (K, kinds)
        faults = tuple(n for j, n in enumerate(OBS_KINDS) if flags[:, j].any())
        held = flags[:, OBS_KINDS.index("obs_hold")]
        notes = []
        # The reference positions are fixed by the first *valid* observation (never by a NaN or
        # a stale one), backed off to t = 0 along the reference speed (see policy.references).
        ego_s_ref0 = first_reference(s.ego_s_ref0, x_ego, t, self.ego_mpc.v_ref_m_s)
        prev_refs = s.nv_s_ref0 or (None,) * self.K
        nv_s_ref0 = [first_reference(prev_refs[i], None if held[i] else x_nv[i], t,
                                     self.nv_v_refs[i]) for i in range(self.K)]

        predicted = False
        if held.any():  # stale, known from the (deterministic) schedule
            x_nv[held] = np.nan
            notes.append("stale NV observation (obs_hold)")
        missing = ~np.all(np.isfinite(x_nv), axis=1)
        prev_nv = np.asarray(s.plan.nv_states, float) if s.plan is not None else None
        if (missing.any() and np.all(np.isfinite(x_ego))
                and np.all(np.isfinite(alpha)) and prev_nv is not None
                and s.predicted_run < MAX_PREDICTED_STEPS
                and np.all(np.isfinite(prev_nv[missing, 1]))):
            notes.append(f"non-finite NV observation {x_nv}: using the previous plan's "
                         f"prediction {prev_nv[missing, 1]}")
            x_nv[missing] = prev_nv[missing, 1]
            predicted = True
        finite = (np.all(np.isfinite(x_ego)) and np.all(np.isfinite(x_nv))
                  and np.all(np.isfinite(alpha)))
        if finite:
            # An NV whose state is the plan's stand-in and had no valid observation yet.
            nv_s_ref0 = [first_reference(r, x_nv[i], t, self.nv_v_refs[i]) if r is None else r
                         for i, r in enumerate(nv_s_ref0)]
        if finite:
            try:
                update = self.miqp.update(t, x_ego, ul_applied=ul_applied,
                                          ego_s_ref0=ego_s_ref0,
                                          **self._nv_args(x_nv, alpha, nv_s_ref0))
            except ValueError as exc:
                finite = False
                notes.append(str(exc))
        else:
            notes.append(f"non-finite input: ego {x_ego}, nv {x_nv}, alpha {alpha}")
        if finite:
            guess = (self.miqp.shifted_guess(s.plan)
                     if (self.warm_start and s.plan is not None) else None)
            k = int(round(t / self.ego_mpc.dt_s))
            kind = self._injector.solver_fault(k) if self._injector is not None else None
            if kind is not None:
                faults = faults + (kind,)
            try:
                res, _ = faulty_solve(solve, self._injector, k, self.miqp.prog,
                                      backend=self.backend, time_limit_s=self.time_limit_s,
                                      initial_guess=guess, branch_priority=self._priority,
                                      structured=self._merge_bnb.bound(update))
            except Exception as exc:  # never crash mid-run: record it and fall back
                res, solver_status = None, "exception"
                notes.append(f"solver raised {type(exc).__name__}: {exc}")
            if res is None and solver_status != "exception":
                solver_status = "no_result"
                notes.append("solver returned no result")
            if res is not None:
                solver_status = res.status
                if res.is_success():
                    why = self._usable(res, x_ego)
                    if why:
                        solver_status = "unusable_point"
                        notes.append(why)
                    else:
                        plan = self.miqp.unpack(res.get_x_val(), t)
                        status = ("optimal" if res.status == "optimal"
                                  else "time_limit_incumbent")
        if plan is None:
            plan = self._shifted_if_feasible(s.plan, x_ego, x_nv) if finite else None
            if plan is not None:
                status = "fallback_shifted"
            elif (finite and solver_status == "infeasible"
                  and self.ego_mpc.soft_gap_fallback):
                plan = self._soft_gap_plan(t, x_ego, x_nv, ul_applied, alpha, ego_s_ref0,
                                           nv_s_ref0, guess, notes)
                status = "fallback_soft_gap" if plan is not None else "fallback_safe_stop"
            else:
                status = "fallback_safe_stop" if finite else "bad_input"
        if predicted and status != "fallback_safe_stop":
            status = "predicted_nv"
        if plan is not None:
            command = (float(plan.ego_inputs[0, 0]), float(plan.ego_inputs[0, 1]))
        else:
            command = self._safe_command(x_ego, self._nearest_nv(x_ego, x_nv))
        if res is not None and res.detail:
            notes.append(res.detail)
        detail = "; ".join(notes)
        usable = res is not None and solver_status == res.status and res.is_success()
        record = StepRecord(
            t=t, status=status,
            backend=res.backend if res is not None else "none",
            solver_status=solver_status,
            solve_time_s=res.solve_time_s if res is not None else 0.0,
            nodes=int(res.nodes) if res is not None else 0,
            cost=float(res.get_optimal_cost()) if usable else math.nan,
            command=command, detail=detail, faults=faults, miqp_update=update,
            nv_plan=(_nested(np.asarray(plan.nv_states, float)) if plan is not None else ()))
        new = ControllerState(command=command, plan=plan if plan is not None else None,
                              record=record, ego_s_ref0=ego_s_ref0,
                              nv_s_ref0=tuple(nv_s_ref0),
                              predicted_run=s.predicted_run + 1 if predicted else 0)
        state.get_mutable_abstract_state(self._state_index).set_value(new)

    # ------------------------------------------------------------------ outputs
    def _calc_command(self, context, output: BasicVector) -> None:
        output.SetFromVector(np.asarray(self._get(context).command))

    def _plan_or_hold(self, context, which: str) -> np.ndarray:
        s = self._get(context)
        n = 5 if which == "ego" else 3 * self.K
        if s.plan is None:
            return np.full((self.N + 1) * n, np.nan)
        arr = s.plan.ego_states if which == "ego" else s.plan.nv_states
        return arr.reshape(-1)

    def _calc_ego_plan(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._plan_or_hold(context, "ego"))

    def _calc_nv_plan(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._plan_or_hold(context, "nv"))

    def _calc_stats(self, context, output: BasicVector) -> None:
        r = self._get(context).record
        if r is None:
            output.SetFromVector(np.array([-1.0, 0.0, 0.0, math.nan, -1.0]))
            return
        stats = SolverStats(np.zeros(5))
        stats.status_code, stats.solve_time_s = STATUS_CODES[r.status], r.solve_time_s
        stats.nodes, stats.cost = r.nodes, r.cost
        stats.backend_index = BACKENDS.index(r.backend) if r.backend in BACKENDS else -1
        output.SetFromVector(stats[:])

    def _calc_record(self, context, output) -> None:
        # Always set: an output's storage is reused, so leaving it would show a stale record
        # (e.g. of another run after the context was reset).
        r = self._get(context).record
        output.set_value(NO_RECORD if r is None else r)
