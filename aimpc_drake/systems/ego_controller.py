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
finite or not admissible): the pure rules of :mod:`aimpc_drake.policy.fallback` (shifted plan,
optional soft gap, safe stop); this system reads its ports, conditions the inputs, solves, asks
the ladder and records what it chose.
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

from .. import actuator_lag
from ..faults import OBS_KINDS, SOLVER_KINDS, FaultInjector
from ..formulations.contingency import ContingencyMiqp
from ..formulations.joint_miqp import JointMiqp, MiqpUpdate, Plan
from ..methods import CONTINGENCY, fixed_weights, method_weights, nv_prediction, parse_method
from ..params import (ContingencyParams, EgoMpcParams, FaultParams, RoadParams, Scenario,
                      VehicleParams)
from ..policy import contingency as contingency_rules
from ..policy import band, fallback, traffic
from ..policy.references import first_reference
from ..solvers import BACKENDS, solve
from ..solvers.faulty import faulty_solve
from ..solvers.contingency_bnb import StructuredContingencyBnb
from ..solvers.merge_bnb import StructuredMergeBnb
from ._naming import default_name

MAX_PREDICTED_STEPS = 3  # dead reckoning on the plan's NV prediction for at most 1.2 s

STATUS_NAMES = ("optimal", "time_limit_incumbent", "fallback_shifted", "fallback_safe_stop",
                "bad_input", "predicted_nv", "fallback_soft_gap")
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}
#: Named view of the ``solver_stats`` output (and its log): ``SolverStats(v).solve_time_s``.
SolverStats = namedview("SolverStats", ("status_code", "solve_time_s", "nodes", "cost",
                                        "backend_index"))


@dataclass(frozen=True)
class StepRecord:
    """What one controller step did (the ``step_record`` output; ``ClosedLoop.step_records``).

    Attributes:
        t: the step's time t_k [s].
        status: what the step applied, one of ``STATUS_NAMES``: ``optimal`` (the MIQP's proven
            optimum), ``time_limit_incumbent`` (the best admissible point at the time limit),
            ``fallback_shifted`` / ``fallback_soft_gap`` / ``fallback_safe_stop`` (the ladder's
            rungs, :mod:`aimpc_drake.policy.fallback`), ``bad_input`` (a non-finite input: safe
            stop), ``predicted_nv`` (solved on the previous plan's NV prediction in place of a
            missing observation).
        backend: the solver backend that ran (``"none"`` when nothing was solved).
        solver_status: the seam's status of the step's solve (``solvers.result.STATUSES``), or
            ``not_solved``, ``exception``, ``no_result``, ``unusable_point``.
        solve_time_s: the solve's wall time [s] (0 when nothing was solved).
        nodes: branch-and-bound nodes of the solve.
        cost: the MIQP's optimal cost (NaN unless the solve's point was applied).
        command: the applied command (u_a [m/s^2], u_l lane command 0/1), held until t_k + dt.
        detail: notes, ``"; "``-joined: fallback reasons, the solver's own detail.
        faults: fault kinds injected at this step (:mod:`aimpc_drake.faults`).
        miqp_update: what the step's MIQP was set to (:class:`MiqpUpdate`; None: not solved);
            ``miqp_update.inputs()`` re-solves the same instance elsewhere.
        nv_plan: the NV states [s, v, a] the applied plan predicts at t, t + dt, ..., t + N dt,
            per NV: (K, N+1, 3) as nested tuples; () when no plan was applied.
        belief: method ``contingency``: the step's p(h) over the hypotheses
            (``formulations.contingency.HYPOTHESES``); () otherwise.
        branch_plans: method ``contingency``: each branch's ego states (H, N+1, 5) as nested
            tuples; () otherwise or when no plan was applied.
    """

    t: float
    status: str
    backend: str
    solver_status: str
    solve_time_s: float
    nodes: int
    cost: float
    command: tuple[float, float]
    detail: str = ""
    faults: tuple[str, ...] = ()
    miqp_update: MiqpUpdate | None = None
    nv_plan: tuple = ()
    belief: tuple = ()
    branch_plans: tuple = ()

    def __deepcopy__(self, memo):
        # Frozen, and every field is immutable (MiqpUpdate's arrays are read-only): Drake copies
        # abstract values on every update of the step-record log, so sharing keeps that O(1).
        return self


def _nested(a: np.ndarray):
    """An array as nested tuples of floats (immutable, for a frozen record)."""
    def tup(x, depth):
        return tuple(x) if depth == 1 else tuple(tup(y, depth - 1) for y in x)
    a = np.asarray(a, dtype=float)
    return tup(a.tolist(), a.ndim)


NO_RECORD = StepRecord(0.0, "none", "none", "none", 0.0, 0, math.nan, (0.0, 0.0))  # before step 0


@dataclass(frozen=True)
class ControllerState:
    command: tuple[float, float] = (0.0, 0.0)  # (u_a, u_l) held until the next update
    plan: Plan | None = None
    record: StepRecord | None = None
    ego_s_ref0: float | None = None
    nv_s_ref0: tuple | None = None  # per NV, None until its first valid observation
    nv_ids: tuple | None = None  # per NV, the car its reference belongs to (``nv_identity``)
    predicted_run: int = 0  # consecutive steps on a predicted NV state
    # Method contingency: the target NV and each hypothesis's prediction of its acceleration
    # at this step (made at the previous one), and the window of one-step residuals (W, H).
    hyp_target: int = -1
    hyp_pred: tuple = ()
    residuals: tuple = ()
    # The actuator's output after the held command (ego_mpc.actuator_lag_s > 0; nan: unknown,
    # the measured acceleration is taken, as the plant starts with it).
    w_act: float = math.nan

    def __post_init__(self) -> None:
        if self.plan is not None:   # shared between copies (below): its arrays read-only
            for v in vars(self.plan).values():
                if isinstance(v, np.ndarray):
                    v.flags.writeable = False

    def __deepcopy__(self, memo):
        # Frozen, the plan's arrays read-only, every other field immutable: Drake copies the
        # abstract state on every event, and sharing keeps that O(1).
        return self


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
        nv_identity (K): which car each NV slot holds (any numbers; SUMO traffic's slots,
            :mod:`aimpc_drake.systems.sumo_traffic`): when slot i's changes, its reference
            position s_ref0 is re-fixed by the new car's observation; unconnected: the same
            cars throughout.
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
                 nv_follow_gap_m: float | None = None,
                 contingency: ContingencyParams | None = None, name: str | None = None):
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
        # Method contingency: one branch per NV hypothesis (formulations.contingency); the
        # ladder's safe stop and the admissibility test use its first branch's program.
        self.contingency = (contingency or ContingencyParams()) if method == CONTINGENCY \
            else None
        if self.contingency is not None:
            self.miqp = ContingencyMiqp(vehicle, road, ego_mpc, tuple(self.nv_v_refs),
                                        params=self.contingency, nv_lanes=nv_lanes,
                                        nv_leaders=nv_leaders, nv_follow_gap_m=nv_follow_gap_m)
            self._base = self.miqp.base
            self._merge_bnb = StructuredContingencyBnb(self.miqp)
        else:
            self.miqp = self._base = JointMiqp(
                vehicle, road, ego_mpc, tuple(self.nv_v_refs), self.mode, nv_lanes=nv_lanes,
                nv_leaders=nv_leaders, nv_follow_gap_m=nv_follow_gap_m)
            self._merge_bnb = StructuredMergeBnb(self.miqp)  # handed to the seam per solve
        self.nv_lanes, self.nv_leaders = tuple(self.miqp.nv_lanes), tuple(self.miqp.nv_leaders)
        self._priority = self.miqp.branch_priority()
        N = self.N = ego_mpc.N
        dt = ego_mpc.dt_s

        self._ego_in = self.DeclareVectorInputPort("ego_state", 5)
        self._nv_in = self.DeclareVectorInputPort("nv_state", 3 * K)
        self._alpha_in = (self.DeclareVectorInputPort("alpha", 3 * K) if self.adaptive
                          else None)
        self._obs_faults_in = self.DeclareVectorInputPort("obs_faults", len(OBS_KINDS) * K)
        self._identity_in = self.DeclareVectorInputPort("nv_identity", K)
        self._injector = (FaultInjector(solver_faults, dt)
                          if solver_faults is not None
                          and any(solver_faults.rate(k) > 0 for k in SOLVER_KINDS) else None)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(ControllerState()))
        self.period_s = float(dt)   # the command changes only at multiples of it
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
        ``nv_mpc.follow_gap_m``, the ``solver_*`` kinds of ``faults``, ``contingency`` (read by that
        method only) and, for a fixed-weight
        method, its weights (``oracle``: each NV's true ``q``; :func:`methods.fixed_weights`);
        keyword arguments as for the constructor."""
        kwargs.setdefault("solver_faults", scenario.faults)
        kwargs.setdefault("contingency", scenario.contingency)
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

    def _safe_command(self, x_ego: np.ndarray, x_nv: np.ndarray | None = None
                      ) -> tuple[float, float]:
        """The safe stop (``policy.fallback.safe_command``) against NV state ``x_nv``."""
        return fallback.safe_command(self._base, x_ego, x_nv)

    def _obs_flags(self, context) -> np.ndarray:
        """Observation-fault flags on the ``obs_faults`` port at this step, (K, kinds) bool
        (from ``NvObservationFaults``, one per NV; unconnected: none)."""
        if not self._obs_faults_in.HasValue(context):
            return np.zeros((self.K, len(OBS_KINDS)), bool)
        return np.asarray(self._obs_faults_in.Eval(context), float).reshape(self.K, -1) > 0.5

    def _soft_gap_plan(self, t, x_ego, x_nv, ul_applied, alpha, ego_s_ref0, nv_s_ref0, guess,
                       notes, extra) -> Plan | None:
        """Rung 2 of the ladder, after a *proven infeasible* MIQP: the same MIQP solved with the
        candidate spacings of ``policy.fallback.soft_gap_spacings`` in order; the first that is
        feasible is used; None if none is, or if the structured search cannot prove one."""
        m = self.miqp
        for theta, spacing in fallback.soft_gap_spacings(m):
            try:
                upd = m.update(t, x_ego, ul_applied=ul_applied, ego_s_ref0=ego_s_ref0,
                               spacing_m=spacing, **self._nv_args(x_nv, alpha, nv_s_ref0),
                               **extra)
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
            if res is not None and res.is_success() and not fallback.unusable_reason(
                    m, res.get_x_val(), x_ego):
                notes.append(f"soft gap: {res.status}, {theta:g} of the gap kept at the next "
                             f"step (spacing {np.round(spacing[:4], 2)} m)")
                return m.unpack(res.get_x_val(), t)
            notes.append(f"soft gap {theta}: {getattr(res, 'status', 'no result')}")
        return None

    def _residuals(self, s: ControllerState, x_nv: np.ndarray, stand_in: bool) -> tuple:
        """The contingency belief's window after this step's observation: the previous
        window (emptied when the target NV changed) with the residuals a_observed -
        a_predicted per hypothesis appended, at most ``window`` rows; unchanged without a
        valid observation of the target or a prediction of it."""
        W = self.contingency.window
        rows = tuple(s.residuals)
        tgt = s.hyp_target
        if tgt < 0 or not s.hyp_pred:
            return rows
        obs = x_nv[tgt]
        if stand_in or not np.all(np.isfinite(obs)):
            return rows
        r = float(obs[2]) - np.asarray(s.hyp_pred, float)
        if not np.all(np.isfinite(r)):
            return rows
        return (rows + (tuple(map(float, r)),))[-W:]

    # ------------------------------------------------------------------ update
    def _update(self, context, state) -> None:
        s = self._get(context)
        t = context.get_time()
        x_ego = np.asarray(self._ego_in.Eval(context), float)
        x_nv = self._x_nv(context)        # (K, 3)
        alpha = self._alpha(context)      # (K, 3)
        ul_applied = int(round(s.command[1]))
        lam = self.ego_mpc.actuator_lag_s
        w_act = None
        if lam > 0.0:
            w_act = s.w_act if math.isfinite(s.w_act) else float(x_ego[2])
        plan, res, detail, solver_status = None, None, "", "not_solved"
        update = None
        flags = self._obs_flags(context)  # (K, kinds)
        faults = tuple(n for n, on in zip(OBS_KINDS, flags.any(axis=0).tolist()) if on)
        held = flags[:, OBS_KINDS.index("obs_hold")]
        notes = []
        # The reference positions are fixed by the first *valid* observation (never by a NaN or
        # a stale one), backed off to t = 0 along the reference speed (see policy.references).
        ego_s_ref0 = first_reference(s.ego_s_ref0, x_ego, t, self.ego_mpc.v_ref_m_s)
        prev_refs = s.nv_s_ref0 or (None,) * self.K
        nv_ids = (tuple(float(x) for x in self._identity_in.Eval(context))
                  if self._identity_in.HasValue(context) else None)
        if nv_ids is not None and s.nv_ids is not None:   # another car in a slot: a new reference
            prev_refs = tuple(None if a != b else r
                              for r, a, b in zip(prev_refs, nv_ids, s.nv_ids))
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
        # Method contingency: the belief from the window of one-step residuals of the target
        # NV's acceleration (policy.contingency); a stand-in NV state is no observation.
        extra, residuals, belief = {}, s.residuals, None
        if self.contingency is not None:
            residuals = self._residuals(s, x_nv, predicted or held.any())
            belief = contingency_rules.belief_from_residuals(
                np.array(residuals).reshape(-1, 3), self.contingency)
            extra = {"belief": belief}
        if w_act is not None:   # the lagged car's first-command bound (JointMiqp.update)
            extra = {**extra, "w_act": w_act}
        if finite:
            try:
                update = self.miqp.update(t, x_ego, ul_applied=ul_applied,
                                          ego_s_ref0=ego_s_ref0,
                                          **self._nv_args(x_nv, alpha, nv_s_ref0), **extra)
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
                    why = fallback.unusable_reason(self.miqp, res.get_x_val(), x_ego)
                    if why:
                        solver_status = "unusable_point"
                        notes.append(why)
                    else:
                        plan = self.miqp.unpack(res.get_x_val(), t)
                        status = ("optimal" if res.status == "optimal"
                                  else "time_limit_incumbent")
        if plan is None:
            if not finite:
                plan = None
            elif self.contingency is not None:
                plan = contingency_rules.shifted_plan(self.miqp, s.plan, update, x_ego, x_nv)
            else:
                plan = fallback.shifted_plan(self.miqp, s.plan, x_ego, x_nv)
            if plan is not None:
                status = "fallback_shifted"
            elif (finite and solver_status == "infeasible"
                  and self.ego_mpc.soft_gap_fallback):
                plan = self._soft_gap_plan(t, x_ego, x_nv, ul_applied, alpha, ego_s_ref0,
                                           nv_s_ref0, guess, notes, extra)
                status = "fallback_soft_gap" if plan is not None else "fallback_safe_stop"
            else:
                status = "fallback_safe_stop" if finite else "bad_input"
        if predicted and status != "fallback_safe_stop":
            status = "predicted_nv"
        if plan is not None:
            command = (float(plan.ego_inputs[0, 0]), float(plan.ego_inputs[0, 1]))
        else:
            # The one-NV safe stop, kept behind the target-lane car ahead (K NVs).
            x_cmd = x_ego if w_act is None else np.append(x_ego[:5], w_act)
            command = traffic.safe_command(self._base, x_cmd, x_nv, self.nv_lanes,
                                           self.road.nv_lane)
        if self.ego_mpc.band_guard and np.all(np.isfinite(x_nv)):
            command, note = band.band_guard(self._base, x_ego, x_nv, self.nv_lanes,
                                            self.road.nv_lane, command,
                                            from_plan=plan is not None)
            if note:
                notes.append(note)
        if w_act is not None and np.all(np.isfinite(x_ego[:3])) and math.isfinite(command[0]):
            command = (actuator_lag.no_reverse(float(x_ego[1]), float(x_ego[2]), w_act,
                                               command[0], self.vehicle, self.ego_mpc.dt_s,
                                               lam), command[1])
        if res is not None and res.detail:
            notes.append(res.detail)
        detail = "; ".join(notes)
        usable = res is not None and solver_status == res.status and res.is_success()
        hyp_target, hyp_pred, branch_plans = -1, (), ()
        if self.contingency is not None and update is not None:
            bplans = None
            if plan is not None:
                bplans = self.miqp.unpack_all(plan.x, t).plans
                branch_plans = tuple(_nested(np.asarray(b.ego_states, float)) for b in bplans)
            hyp_target = update.target
            hyp_pred = tuple(map(float, contingency_rules.one_step_predictions(update, bplans)))
        record = StepRecord(
            t=t, status=status,
            backend=res.backend if res is not None else "none",
            solver_status=solver_status,
            solve_time_s=res.solve_time_s if res is not None else 0.0,
            nodes=int(res.nodes) if res is not None else 0,
            cost=float(res.get_optimal_cost()) if usable else math.nan,
            command=command, detail=detail, faults=faults, miqp_update=update,
            nv_plan=(_nested(np.asarray(plan.nv_states, float)) if plan is not None else ()),
            belief=() if belief is None else tuple(map(float, belief)),
            branch_plans=branch_plans)
        new = ControllerState(command=command, plan=plan if plan is not None else None,
                              record=record, ego_s_ref0=ego_s_ref0,
                              nv_s_ref0=tuple(nv_s_ref0),
                              nv_ids=nv_ids,
                              predicted_run=s.predicted_run + 1 if predicted else 0,
                              hyp_target=hyp_target, hyp_pred=hyp_pred, residuals=residuals,
                              w_act=(math.nan if w_act is None else actuator_lag.next_actuator(
                                  w_act, command[0], self.ego_mpc.dt_s, lam)))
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
