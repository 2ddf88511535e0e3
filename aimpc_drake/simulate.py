"""Run a closed loop with Drake's Simulator and collect logs and metrics (any K, any driver)."""

from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from .diagram import ClosedLoop, SumoNv, build_closed_loop, build_free_nvs
from .faults import faults_injected
from .methods import ORACLE_TRACKING
from .metrics import (Metrics, compute_metrics, nv_prediction_error, nv_stage_cost,
                      time_stats_ms, weight_error)
from .params import Scenario
from .safety_measures import SafetyMeasures, safety_measures
from .systems.ego_controller import StepRecord
from .tracking import tracking_json
from .systems._nv_driver import DRIVER_STATUS_NAMES
from .systems.estimator import STATUS_NAMES as EST_STATUS_NAMES
from .systems.nv_controller import STATUS_NAMES as NV_STATUS_NAMES

#: Version of the ``run --json`` schema (docs/json.md).
JSON_SCHEMA = 2


@dataclass
class RunResult:
    """One closed-loop run.  Per-NV arrays have a leading NV axis (K, NV 1 first)."""

    scenario: Scenario
    method: str
    metrics: Metrics
    t: np.ndarray              # dense log times (n,)
    ego: np.ndarray            # (n, 5)
    command: np.ndarray        # (n, 2) held ego command
    nv: np.ndarray             # (K, n, 3)
    nv_u: np.ndarray           # (K, n) each NV's command (SUMO: its acceleration)
    steps: tuple[StepRecord, ...]
    nv_status: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))  # (K, m, 3)
    # The weights the joint MIQP used at each step (aimpc: the estimators' outputs), per NV:
    # times (m,) and (K, m, 3); empty for cv / ca.
    alpha_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    estimator_status: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    # Surrogate safety measures against each target-lane NV (None for a left-lane NV).
    safety: tuple[SafetyMeasures | None, ...] = ()
    # Each MPC step's plans as they were at that step (PlanRecorder): step times (S,), the
    # weights the step used (S, K, 3; NaN for cv/ca), the ego plan (S, N+1, 5) and the
    # predicted NVs (S, K, N+1, 3); NaN where a step had no plan (safe stop).
    plan_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan_alpha: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    ego_plans: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 5)))
    nv_plans: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0, 3)))
    sumo: dict | None = None   # SUMO co-simulation only: collisions, SSM (aimpc_drake.cosim)
    sumo_stats: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # SUMO's log
    # SUMO traffic only: which car each NV slot held at the dense log instants, (n, K)
    # (SUMO's insertion index >= 0; a phantom < 0; aimpc_drake.systems.sumo_traffic)
    nv_identity: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    # Each NV driver's ``nv_nature`` log (rows [q (3), v_ref, switched, t_switch] at the
    # sampling instants) for a switching NV or oracle-tracking, else None; NV 1 first.
    nv_natures: tuple = ()

    def tracking(self, i: int) -> dict | None:
        """NV ``i``'s switch and how the estimate followed it
        (:func:`aimpc_drake.tracking.tracking_json`); None for a run with no switch, default
        estimator options and no oracle-tracking (its JSON is then unchanged)."""
        sc = self.scenario
        if not (any(n.switch is not None for n in sc.nvs)
                or self.method == ORACLE_TRACKING
                or (self.method == "aimpc" and (sc.estimator.forgetting != 1.0
                                                or sc.estimator.change != "off"))):
            return None
        nature = self.nv_natures[i] if i < len(self.nv_natures) else None
        alpha = self.alpha[i] if len(self.alpha) > i and len(self.alpha_t) else np.zeros((0, 3))
        status = (self.estimator_status[i] if len(self.estimator_status) > i
                  else np.zeros((0, 4)))
        return tracking_json(sc, self.method, i, nature, self.alpha_t, alpha, self.alpha_t,
                             status, self.steps, self.t, self.nv[i], sc.dt_s, True,
                             ego=self.ego)

    @property
    def n_nv(self) -> int:
        return len(self.nv)

    @property
    def backends_used(self) -> list[str]:
        return sorted({s.backend for s in self.steps if s.backend != "none"})

    @property
    def nv_model(self) -> str:
        if self.sumo is not None:
            return f"sumo-{self.sumo['nv_model']}"
        models = self.scenario.nv_models()
        return models[0] if len(set(models)) == 1 else ",".join(models)

    def has_true_weights(self, i: int) -> bool:
        """Whether NV ``i`` has true weights: a QCQP NV (not a rule or replay driver, not
        SUMO's NV; in mixed traffic each NV by its own driver)."""
        return not len(self.sumo_stats) and self.scenario.nv_models()[i] == "qcqp"

    def observations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t (m,), NV states (K, m, 3), ego states (m, 5)) at the sampling instants k dt of
        the dense log: the true states the estimators observe without faults (the rows of
        ``aimpc run --impute-csv``)."""
        dt = self.scenario.dt_s
        steps = np.arange(int(np.floor(self.t[-1] / dt + 1e-9)) + 1) * dt
        idx = np.array([int(np.argmin(np.abs(self.t - tk))) for tk in steps])
        return self.t[idx].copy(), self.nv[:, idx].copy(), self.ego[idx].copy()

    def solve_time_ms(self) -> dict:
        return time_stats_ms(s.solve_time_s for s in self.steps if s.backend != "none")

    def status_counts(self) -> dict[str, int]:
        return dict(Counter(s.status for s in self.steps))

    @staticmethod
    def _code_counts(log: np.ndarray, names: dict[int, str]) -> dict[str, int]:
        """Per-step status codes (column 0 of a logged status vector) counted by name."""
        counts: Counter = Counter()
        for code in (log[:, 0] if len(log) else ()):
            counts[names.get(int(code), str(int(code))) if np.isfinite(code) else "none"] += 1
        return dict(counts)

    def nv_status_counts(self, i: int) -> dict[str, int]:
        names = dict(enumerate(NV_STATUS_NAMES))
        names.update(DRIVER_STATUS_NAMES)
        return self._code_counts(self.nv_status[i], names)

    def estimator_status_counts(self, i: int) -> dict[str, int] | None:
        if not len(self.estimator_status):
            return None
        return self._code_counts(self.estimator_status[i], dict(enumerate(EST_STATUS_NAMES)))

    def weight_error(self, i: int) -> dict | None:
        """NV ``i``'s weight error (:func:`metrics.weight_error`, the max-abs norm), or None
        where the NV has no true weights (:meth:`has_true_weights`) or the method
        uses none (cv, ca)."""
        if not len(self.alpha) or not self.has_true_weights(i):
            return None
        return weight_error(self.alpha[i], self.scenario.nvs[i].q)

    def nv_json(self, i: int) -> dict:
        """NV ``i``'s entry of ``to_json()["nvs"]``."""
        m, spec = self.metrics, self.scenario.nvs[i]
        safety = self.safety[i] if i < len(self.safety) else None
        return {
            "index": i + 1, "lane": spec.lane,
            "travel_m": m.nv_travel_m[i],
            "hindrance_m": None if m.nv_hindrance_m is None else m.nv_hindrance_m[i],
            "cost_increase": None if m.nv_cost_increase is None else m.nv_cost_increase[i],
            "safety": None if safety is None else safety.to_json(),
            "alpha_history": ([[float(t), *map(float, a)]
                               for t, a in zip(self.alpha_t, self.alpha[i])]
                              if len(self.alpha) else []),
            # Does the MIQP predict the NV, and how far are its weights from the truth?
            "nv_prediction_error": nv_prediction_error(self.steps, self.t, self.nv[i],
                                                       self.scenario.dt_s, nv_index=i),
            "weight_error": self.weight_error(i),
            "nv_status_counts": self.nv_status_counts(i),
            "estimator_status_counts": self.estimator_status_counts(i),
            **({} if self.tracking(i) is None else {"tracking": self.tracking(i)}),
        }

    def to_json(self) -> dict:
        """The run as one JSON object (schema :data:`JSON_SCHEMA`, docs/json.md): aggregates
        over the NVs at the top, each NV's details in ``nvs`` (NV 1 first)."""
        m = self.metrics
        idx = [int(np.argmin(np.abs(self.t - s.t))) for s in self.steps]
        traj = [{"t": round(float(self.t[i]), 6),
                 "ego_s": float(self.ego[i, 0]), "ego_v": float(self.ego[i, 1]),
                 "ego_a": float(self.ego[i, 2]), "ego_l": float(self.ego[i, 3]),
                 "nv_s": [float(x) for x in self.nv[:, i, 0]],
                 "nv_v": [float(x) for x in self.nv[:, i, 1]],
                 "nv_a": [float(x) for x in self.nv[:, i, 2]],
                 "u_a": float(self.steps[j].command[0]), "u_l": float(self.steps[j].command[1]),
                 "status": self.steps[j].status,
                 **({"belief": list(self.steps[j].belief)} if self.steps[j].belief else {})}
                for j, i in enumerate(idx)]
        return {
            "schema": JSON_SCHEMA,
            "scenario": self.scenario.name, "method": self.method, "nv_model": self.nv_model,
            "n_nv": self.n_nv, "backend": ",".join(self.backends_used) or "none",
            "merged": m.merged, "merge_position": m.merge_position,
            "merge_slot": m.merge_slot, "merge_gap": m.merge_gap,
            "merge_time_s": m.merge_time_s, "ran_off_ramp": m.ran_off_ramp,
            "collision": m.collision, "nv_collision": m.nv_collision, "min_gap_m": m.min_gap_m,
            "ego_rms_jerk": m.ego_rms_jerk, "ego_max_jerk": m.ego_max_jerk,
            "solve_time_ms": self.solve_time_ms(),
            "solver_status_counts": self.status_counts(),
            "steps": len(self.steps),
            "faults_injected": faults_injected(self.steps),
            **({} if self.sumo is None else {"sumo": self.sumo}),
            "nvs": [self.nv_json(i) for i in range(self.n_nv)],
            "trajectory": traj,
        }


#: ((travel per NV), (own stage cost per NV or None)) of the undisturbed NVs per scenario: a
#: pure cache (the run is a function of the frozen Scenario and the NV source, plus the
#: replayed file's bytes for ``nv_driver.model: replay``).
_FREE_NV_CACHE: dict[tuple, tuple[tuple, tuple]] = {}


def _free_nv_key(scenario: Scenario, sumo: SumoNv | None) -> tuple:
    """The cache key: the Scenario's full repr, the SUMO model and, for a replay, a hash of
    the file it reads (the same path may hold another recording later)."""
    content = ""
    if "replay" in scenario.nv_models():
        try:
            content = hashlib.sha256(Path(scenario.nv_driver.replay_csv).read_bytes()).hexdigest()
        except OSError:
            content = "unreadable"  # the run itself reports the error
    return repr(scenario), None if sumo is None else sumo.nv_model, content


def free_nv_values(scenario: Scenario, logs, context, sumo: SumoNv | None = None
                   ) -> tuple[tuple, tuple]:
    """((travel per NV), (own stage cost per NV)) from the undisturbed NVs' logs in
    ``context``.  The stage cost is the QCQP NV's own; other drivers have none (None)."""
    travel, cost = [], []
    models = scenario.nv_models()
    for i, lg in enumerate(logs):
        log = lg.FindLog(context)
        data = log.data()
        travel.append(float(data[0, -1] - data[0, 0]))
        qcqp = sumo is None and models[i] == "qcqp"
        cost.append(nv_stage_cost(scenario, log.sample_times(), data.T, i) if qcqp else None)
    return tuple(travel), tuple(cost)


def free_nvs(scenario: Scenario, sumo: SumoNv | None = None) -> tuple[tuple, tuple]:
    """:func:`free_nv_values` of the scenario's NVs driving undisturbed (the ego out of their
    keep-out zones; SUMO: no ego in the network), cached per scenario."""
    key = _free_nv_key(scenario, sumo)
    if key not in _FREE_NV_CACHE:
        diagram, _, logs, co, _ = build_free_nvs(scenario, sumo)
        sim = make_simulator(diagram, scenario)
        try:
            sim.AdvanceTo(scenario.sim.duration_s)
        finally:
            if co is not None:
                co.close()
        _FREE_NV_CACHE[key] = free_nv_values(scenario, logs, sim.get_context(), sumo)
    return _FREE_NV_CACHE[key]


def make_simulator(diagram, scenario: Scenario) -> Simulator:
    """Drake's Simulator for ``diagram`` at the scenario's integrator accuracy
    (``sim.integrator_accuracy``): every closed loop and free-NV run is integrated alike."""
    sim = Simulator(diagram)
    sim.get_mutable_integrator().set_target_accuracy(scenario.sim.integrator_accuracy)
    return sim


def advance(sim: Simulator, scenario: Scenario, T: float, progress=None) -> None:
    """Advance ``sim`` to ``T`` (``progress(t, T)`` after each sampling period, if given: the
    same computation, the controllers' events already end an integration step there)."""
    if not T > 0:
        raise ValueError(f"duration {T!r} must be > 0 s")
    if progress is None:
        sim.AdvanceTo(T)
        return
    dt, k = scenario.dt_s, 1
    while k * dt < T - 1e-9:
        sim.AdvanceTo(k * dt)
        progress(k * dt, T)
        k += 1
    sim.AdvanceTo(T)
    progress(T, T)


def run_closed_loop(scenario: Scenario, method: str, backend: str = "auto",
                    time_limit_s: float | None = None, duration_s: float | None = None,
                    hindrance: bool = True, meshcat=None,
                    realtime_rate: float | None = None, progress=None,
                    sumo: SumoNv | None = None) -> RunResult:
    """Build the diagram, run Drake's Simulator for the scenario's duration, compute metrics.

    ``meshcat``: draw the run in this ``Meshcat`` (:mod:`aimpc_drake.viz.meshcat`);
    ``realtime_rate``: the Simulator's target real-time rate (1.0 to watch it live);
    ``progress``: a callable ``progress(t, T)`` called after each sampling period;
    ``sumo``: NV 1 driven by SUMO (:func:`aimpc_drake.cosim.run_sumo` adds SUMO's own
    measures).
    """
    T = scenario.sim.duration_s if duration_s is None else float(duration_s)
    if not T > 0:
        raise ValueError(f"duration {T!r} must be > 0 s")
    loop = build_closed_loop(scenario, method, backend, time_limit_s, meshcat=meshcat,
                             sumo=sumo)
    sim = make_simulator(loop.diagram, scenario)
    if realtime_rate is not None:
        sim.set_target_realtime_rate(float(realtime_rate))
    try:
        sim.Initialize()
        advance(sim, scenario, T, progress)
    finally:
        if loop.sumo is not None:
            loop.sumo.close()
    return collect_result(loop, sim.get_context(), T, hindrance)


def _log(loop: ClosedLoop, context, name: str) -> tuple[np.ndarray, np.ndarray]:
    lg = loop.loggers[name].FindLog(context)
    return lg.sample_times().copy(), lg.data().T.copy()


def collect_result(loop: ClosedLoop, ctx, T: float, hindrance: bool = True,
                   free: tuple | None = None, scenario: Scenario | None = None) -> RunResult:
    """The :class:`RunResult` of a closed loop simulated to ``T`` in the root context ``ctx``
    (``free``: the undisturbed NVs' ((travel,), (cost,)), computed here if None and
    ``hindrance``; ``scenario``: the one the context was set up for, default the loop's)."""
    scenario = loop.scenario if scenario is None else scenario
    method, K = loop.method, loop.n_nv
    t, ego = _log(loop, ctx, "ego")
    _, cmd = _log(loop, ctx, "command")
    nvs = np.array([_log(loop, ctx, f"nv_{i + 1}")[1] for i in range(K)])
    nv_u = np.array([_log(loop, ctx, f"nv_u_{i + 1}")[1][:, 0]
                     if f"nv_u_{i + 1}" in loop.loggers else nvs[i, :, 2] for i in range(K)])
    steps = loop.step_records(ctx)
    sumo = None if loop.sumo is None else SumoNv(loop.sumo.nv_model)
    if free is None:
        free = (None, None)
        if hindrance:
            free = free_nvs(scenario if T == scenario.sim.duration_s
                            else scenario.replace(sim={"duration_s": T}), sumo)
    metrics = compute_metrics(scenario, t, ego, nvs, cmd[:, 0], *free)
    safety = tuple(safety_measures(scenario, t, ego, nvs[i])
                   if n.lane == scenario.road.nv_lane else None
                   for i, n in enumerate(scenario.nvs))
    res = RunResult(scenario, method, metrics, t, ego, cmd, nvs, nv_u, steps, safety=safety)
    res.nv_status = np.array([_log(loop, ctx, f"nv_status_{i + 1}")[1] for i in range(K)])
    if "sumo_stats" in loop.loggers:
        res.sumo_stats = _log(loop, ctx, "sumo_stats")[1]
    if "nv_identity" in loop.loggers:
        res.nv_identity = _log(loop, ctx, "nv_identity")[1]
    ctrl = loop.ego_controller
    ctrl_ctx = ctrl.GetMyContextFromRoot(ctx)
    rec = loop.plans.assemble(loop.plans.GetMyContextFromRoot(ctx),
                              ctrl.GetOutputPort("ego_plan").Eval(ctrl_ctx),
                              ctrl.GetOutputPort("nv_plan").Eval(ctrl_ctx))
    res.plan_t, res.plan_alpha, res.ego_plans, res.nv_plans = rec.t, rec.alpha, rec.ego, rec.nv
    if loop.estimators:
        logs = [_log(loop, ctx, f"alpha_{i + 1}") for i in range(K)]
        res.alpha_t = logs[0][0]
        res.alpha = np.array([a for _, a in logs])
        res.estimator_status = np.array([_log(loop, ctx, f"estimator_status_{i + 1}")[1]
                                         for i in range(K)])
    elif method == ORACLE_TRACKING and len(res.plan_t):   # the true weights each step used
        res.alpha_t = res.plan_t.copy()
        res.alpha = np.asarray(res.plan_alpha, float).transpose(1, 0, 2).copy()
    elif ctrl.nv_weights is not None:  # the weights of a fixed-weight method, every step
        res.alpha_t = np.array([s.t for s in steps])
        res.alpha = np.repeat(np.asarray(ctrl.nv_weights, float)[:, None, :], len(steps),
                              axis=1)
    res.nv_natures = tuple(_log(loop, ctx, f"nv_nature_{i + 1}")[1]
                           if f"nv_nature_{i + 1}" in loop.loggers else None for i in range(K))
    return res

