"""Run a closed loop with Drake's Simulator and collect logs and metrics."""

from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from .diagram import (ClosedLoop, build_closed_loop, fixed_weights, initial_nv_states,
                      initial_states, nv_driver_system)
from .faults import faults_injected
from .methods import parse_method
from .metrics import (Metrics, compute_metrics, compute_metrics_k, nv_prediction_error,
                      nv_stage_cost, time_stats_ms, weight_error)
from .params import Scenario
from .safety_measures import SafetyMeasures, safety_measures
from .systems.ego_controller import StepRecord, single_nv_program
from .systems._nv_driver import DRIVER_STATUS_NAMES
from .systems.estimator import STATUS_NAMES as EST_STATUS_NAMES
from .systems.nv_controller import STATUS_NAMES as NV_STATUS_NAMES
from .systems.nv_controller import NvQcqpController
from .systems.nv_plant import NvPlant

# Where the ego is put for the "undisturbed NV" reference run: far away in a lane the keep-out
# ellipse never reaches.
_FAR_EGO = np.array([-1e4, 0.0, 0.0, -10.0, 0.0])


@dataclass
class RunResult:
    scenario: Scenario
    method: str
    metrics: Metrics
    t: np.ndarray              # dense log times (n,)
    ego: np.ndarray            # (n, 5)
    nv: np.ndarray             # (n, 3)
    command: np.ndarray        # (n, 2) held ego command
    nv_u: np.ndarray           # (n,)
    steps: tuple[StepRecord, ...]
    alpha_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    estimator_status: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    nv_status: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    safety: SafetyMeasures | None = None
    # Each MPC step's plans as they were at that step (PlanRecorder): step times (K,), the alpha
    # the step used (K, 3; NaN for cv/ca), the ego plan (K, N+1, 5) and the predicted NV
    # (K, N+1, 3); NaN rows where a step had no plan (safe stop).
    plan_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan_alpha: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    ego_plans: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 5)))
    nv_plans: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    sumo: dict | None = None   # SUMO co-simulation only: collisions, SSM (aimpc_drake.cosim)
    # K NVs (issue 11): every NV's dense log (K, n, 3) and command (K, n), NV 1 first (``nv``,
    # ``nv_u`` are NV 1's); the per-NV weights (K, steps, 3) and statuses follow the same order.
    # Empty for the single-NV loop.
    nvs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    nv_us: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    alphas: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    nv_statuses: tuple = ()
    estimator_statuses: tuple = ()

    @property
    def n_nv(self) -> int:
        return max(1, len(self.nvs))

    @property
    def backends_used(self) -> list[str]:
        return sorted({s.backend for s in self.steps if s.backend != "none"})

    def observations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t (K,), NV states (K, 3), ego states (K, 5)) at the sampling instants k dt of the
        dense log: the true states the estimator observes without faults (the rows of
        ``aimpc run --impute-csv``)."""
        dt = self.scenario.dt_s
        steps = np.arange(int(np.floor(self.t[-1] / dt + 1e-9)) + 1) * dt
        idx = np.array([int(np.argmin(np.abs(self.t - tk))) for tk in steps])
        return self.t[idx].copy(), self.nv[idx].copy(), self.ego[idx].copy()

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

    def robustness_counts(self) -> dict:
        """What faults were injected, and the NV controller's and the estimator's statuses."""
        names = dict(enumerate(NV_STATUS_NAMES))
        names.update(DRIVER_STATUS_NAMES)
        out = {"faults_injected": faults_injected(self.steps),
               "nv_status_counts": self._code_counts(self.nv_status, names)}
        if self.method == "aimpc":
            out["estimator_status_counts"] = self._code_counts(self.estimator_status,
                                                                dict(enumerate(EST_STATUS_NAMES)))
        return out

    def to_json(self) -> dict:
        if len(self.nvs):
            return self._to_json_k()
        m = self.metrics
        # Per control step (the sampling instants): the dense log at t_k.
        idx = [int(np.argmin(np.abs(self.t - s.t))) for s in self.steps]
        traj = [{"t": round(float(self.t[i]), 6),
                 "ego_s": float(self.ego[i, 0]), "ego_v": float(self.ego[i, 1]),
                 "ego_a": float(self.ego[i, 2]), "ego_l": float(self.ego[i, 3]),
                 "nv_s": float(self.nv[i, 0]), "nv_v": float(self.nv[i, 1]),
                 "nv_a": float(self.nv[i, 2]),
                 "u_a": float(self.steps[j].command[0]), "u_l": float(self.steps[j].command[1]),
                 "status": self.steps[j].status}
                for j, i in enumerate(idx)]
        return {
            "scenario": self.scenario.name,
            "method": self.method,
            "nv_model": (self.scenario.nv_driver.model if self.sumo is None
                         else f"sumo-{self.sumo['nv_model']}"),
            "backend": ",".join(self.backends_used) or "none",
            "merged": m.merged,
            "merge_position": m.merge_position,
            "merge_time_s": m.merge_time_s,
            "ran_off_ramp": m.ran_off_ramp,
            "collision": m.collision,
            "min_gap_m": m.min_gap_m,
            "nv_travel_m": m.nv_travel_m,
            "nv_hindrance_m": m.nv_hindrance_m,
            "nv_cost_increase": m.nv_cost_increase,
            "ego_rms_jerk": m.ego_rms_jerk,
            "ego_max_jerk": m.ego_max_jerk,
            "safety": (safety_measures(self.scenario, self.t, self.ego, self.nv)
                       if self.safety is None else self.safety).to_json(),
            "alpha_history": [[float(t), *map(float, a)] for t, a in zip(self.alpha_t, self.alpha)],
            # Does the MIQP predict the NV, and how far are its weights from the truth?
            "nv_prediction_error": nv_prediction_error(self.steps, self.t, self.nv,
                                                       self.scenario.dt_s),
            # (only for the QCQP NV driver: other drivers have no weights to be compared with)
            "weight_error": (weight_error(self.alpha, self.scenario.nv_mpc.q)
                             if len(self.alpha) and self.scenario.nv_driver.model == "qcqp"
                             else None),
            "solve_time_ms": self.solve_time_ms(),
            "solver_status_counts": self.status_counts(),
            "steps": len(self.steps),
            **self.robustness_counts(),
            **({} if self.sumo is None else {"sumo": self.sumo}),
            "trajectory": traj,
        }


    def _to_json_k(self) -> dict:
        """:meth:`to_json` for K NVs: the same keys, per-NV values as lists (NV 1 first), plus
        ``n_nv``, ``nv_lanes``, ``merge_slot``, ``merge_gap`` and ``nv_collision``."""
        m, sc, K = self.metrics, self.scenario, len(self.nvs)
        specs = sc.nv_specs()
        idx = [int(np.argmin(np.abs(self.t - s.t))) for s in self.steps]
        traj = [{"t": round(float(self.t[i]), 6),
                 "ego_s": float(self.ego[i, 0]), "ego_v": float(self.ego[i, 1]),
                 "ego_a": float(self.ego[i, 2]), "ego_l": float(self.ego[i, 3]),
                 "nv_s": [float(x) for x in self.nvs[:, i, 0]],
                 "nv_v": [float(x) for x in self.nvs[:, i, 1]],
                 "nv_a": [float(x) for x in self.nvs[:, i, 2]],
                 "u_a": float(self.steps[j].command[0]), "u_l": float(self.steps[j].command[1]),
                 "status": self.steps[j].status}
                for j, i in enumerate(idx)]
        names = dict(enumerate(NV_STATUS_NAMES))
        alpha_t = self.alpha_t
        return {
            "scenario": sc.name, "method": self.method, "nv_model": sc.nv_driver.model,
            "n_nv": K, "nv_lanes": [n.lane for n in specs],
            "backend": ",".join(self.backends_used) or "none",
            "merged": m.merged, "merge_position": m.merge_position,
            "merge_slot": m.merge_slot, "merge_gap": m.merge_gap,
            "merge_time_s": m.merge_time_s, "ran_off_ramp": m.ran_off_ramp,
            "collision": m.collision, "nv_collision": m.nv_collision, "min_gap_m": m.min_gap_m,
            "nv_travel_m": list(m.nv_travel_m),
            "nv_hindrance_m": None if m.nv_hindrance_m is None else list(m.nv_hindrance_m),
            "nv_cost_increase": (None if m.nv_cost_increase is None
                                 else list(m.nv_cost_increase)),
            "ego_rms_jerk": m.ego_rms_jerk, "ego_max_jerk": m.ego_max_jerk,
            "safety": [safety_measures(sc, self.t, self.ego, self.nvs[i]).to_json()
                       if specs[i].lane == sc.road.nv_lane else None for i in range(K)],
            "alpha_history": [[float(t), *map(float, self.alphas[:, j].reshape(-1))]
                              for j, t in enumerate(alpha_t)] if len(self.alphas) else [],
            "nv_prediction_error": [nv_prediction_error(self.steps, self.t, self.nvs[i],
                                                        sc.dt_s, nv_index=i) for i in range(K)],
            "weight_error": ([weight_error(self.alphas[i], specs[i].q) for i in range(K)]
                             if len(self.alphas) and self.alphas.shape[1] else None),
            "solve_time_ms": self.solve_time_ms(),
            "solver_status_counts": self.status_counts(),
            "steps": len(self.steps),
            "faults_injected": faults_injected(self.steps),
            "nv_status_counts": [self._code_counts(st, names) for st in self.nv_statuses],
            **({"estimator_status_counts": [
                self._code_counts(st, dict(enumerate(EST_STATUS_NAMES)))
                for st in self.estimator_statuses]} if self.method == "aimpc" else {}),
            "trajectory": traj,
        }


#: (travel, stage cost) of the undisturbed NV per scenario: a pure cache (the run is a function
#: of the frozen Scenario, plus the replayed file's bytes for ``nv_driver.model: replay``).
_FREE_NV_CACHE: dict[tuple[str, str], tuple[float, float]] = {}


def _free_nv_key(scenario: Scenario) -> tuple[str, str]:
    """The cache key: the Scenario's full repr and, for a replay, a hash of the file it reads
    (the same path may hold another recording later)."""
    content = ""
    if scenario.nv_driver.model == "replay":
        try:
            content = hashlib.sha256(Path(scenario.nv_driver.replay_csv).read_bytes()).hexdigest()
        except OSError:
            content = "unreadable"  # the run itself reports the error
    return repr(scenario), content


def _free_nv(scenario: Scenario) -> tuple[float, float]:
    """(travel, own stage cost) of the scenario's NV driving undisturbed (the ego out of its
    keep-out zone)."""
    key = _free_nv_key(scenario)
    if key not in _FREE_NV_CACHE:
        _FREE_NV_CACHE[key] = _simulate_free_nv(scenario)
    return _FREE_NV_CACHE[key]


def build_free_nvs(scenario: Scenario):
    """The undisturbed-NVs diagram of a K-NV scenario: every NV plant and its controller
    (followers still follow their leaders), the ego held far away.  Returns (diagram, loggers
    (K, NV 1 first))."""
    builder = DiagramBuilder()
    x0 = initial_nv_states(scenario)
    far = builder.AddSystem(ConstantVectorSource(_FAR_EGO))
    plants, logs = [], []
    for i in range(len(x0)):
        nv = builder.AddSystem(NvPlant(scenario.vehicle, x0[i], name=f"nv_plant_{i + 1}",
                                         exact=scenario.sim.exact_plants))
        nvc = builder.AddSystem(NvQcqpController.from_scenario(
            scenario, nv=i, name=f"nv_controller_{i + 1}"))
        builder.Connect(far.get_output_port(0), nvc.GetInputPort("ego_state"))
        builder.Connect(nv.GetOutputPort("state"), nvc.GetInputPort("nv_state"))
        builder.Connect(nvc.GetOutputPort("u"), nv.GetInputPort("u"))
        plants.append((nv, nvc))
        logs.append(LogVectorOutput(nv.GetOutputPort("state"), builder, 0.05))
    for i, lead in enumerate(scenario.nv_leaders()):
        if lead >= 0:
            builder.Connect(plants[lead][0].GetOutputPort("state"),
                            plants[i][1].GetInputPort("leader_state"))
    return builder.Build(), logs


def free_nvs(scenario: Scenario) -> tuple[tuple, tuple]:
    """((travel per NV), (own stage cost per NV)) of a K-NV scenario's NVs undisturbed."""
    key = (repr(scenario), "K NVs")
    if key not in _FREE_NV_CACHE:
        diagram, logs = build_free_nvs(scenario)
        sim = make_simulator(diagram, scenario)
        sim.AdvanceTo(scenario.sim.duration_s)
        ctx = sim.get_context()
        travel, cost = [], []
        for i, lg in enumerate(logs):
            log = lg.FindLog(ctx)
            data = log.data()
            travel.append(float(data[0, -1] - data[0, 0]))
            cost.append(nv_stage_cost(scenario, log.sample_times(), data.T, i))
        _FREE_NV_CACHE[key] = (tuple(travel), tuple(cost))
    return _FREE_NV_CACHE[key]


def build_free_nv(scenario: Scenario):
    """The undisturbed-NV diagram: the NV plant and its controller, the ego held far away.
    Returns (diagram, nv_plant, logger)."""
    builder = DiagramBuilder()
    _, x_nv0 = initial_states(scenario)
    nv = builder.AddSystem(NvPlant(scenario.vehicle, x_nv0,
                                   exact=scenario.sim.exact_plants))
    nvc = builder.AddSystem(nv_driver_system(scenario))
    far = builder.AddSystem(ConstantVectorSource(_FAR_EGO))
    builder.Connect(far.get_output_port(0), nvc.GetInputPort("ego_state"))
    builder.Connect(nv.GetOutputPort("state"), nvc.GetInputPort("nv_state"))
    builder.Connect(nvc.GetOutputPort("u"), nv.GetInputPort("u"))
    log = LogVectorOutput(nv.GetOutputPort("state"), builder, 0.05)
    return builder.Build(), nv, log


def free_nv_from_log(scenario: Scenario, log) -> tuple[float, float]:
    """(travel, own stage cost) from the undisturbed NV's log."""
    data = log.data()
    # The stage cost is the QCQP NV's own; other drivers have no such cost (None).
    cost = (nv_stage_cost(scenario, log.sample_times(), data.T)
            if scenario.nv_driver.model == "qcqp" else None)
    return float(data[0, -1] - data[0, 0]), cost


def make_simulator(diagram, scenario: Scenario) -> Simulator:
    """Drake's Simulator for ``diagram`` at the scenario's integrator accuracy
    (``sim.integrator_accuracy``): every closed loop and free-NV run is integrated alike."""
    sim = Simulator(diagram)
    sim.get_mutable_integrator().set_target_accuracy(scenario.sim.integrator_accuracy)
    return sim


def _simulate_free_nv(scenario: Scenario) -> tuple[float, float]:
    diagram, _, log = build_free_nv(scenario)
    sim = make_simulator(diagram, scenario)
    sim.AdvanceTo(scenario.sim.duration_s)
    return free_nv_from_log(scenario, log.FindLog(sim.get_context()))


def _log(loop: ClosedLoop, context, name: str) -> tuple[np.ndarray, np.ndarray]:
    lg = loop.loggers[name].FindLog(context)
    return lg.sample_times().copy(), lg.data().T.copy()


def run_closed_loop(scenario: Scenario, method: str, backend: str = "auto",
                    time_limit_s: float | None = None, duration_s: float | None = None,
                    hindrance: bool = True, meshcat=None,
                    realtime_rate: float | None = None, progress=None) -> RunResult:
    """Build the diagram, run Drake's Simulator for the scenario's duration, compute metrics.

    ``meshcat``: draw the run in this ``Meshcat`` (:mod:`aimpc_drake.viz.meshcat`);
    ``realtime_rate``: the Simulator's target real-time rate (1.0 to watch it live);
    ``progress``: a callable ``progress(t, T)`` called after each sampling period (the
    Simulator then advances period by period, the same computation: the controllers' events
    already end an integration step there).
    """
    loop = build_closed_loop(scenario, method, backend, time_limit_s, meshcat=meshcat)
    sim = make_simulator(loop.diagram, scenario)
    if realtime_rate is not None:
        sim.set_target_realtime_rate(float(realtime_rate))
    sim.Initialize()
    T = scenario.sim.duration_s if duration_s is None else float(duration_s)
    if not T > 0:
        raise ValueError(f"duration {T!r} must be > 0 s")
    if progress is None:
        sim.AdvanceTo(T)
    else:
        dt, k = scenario.dt_s, 1
        while k * dt < T - 1e-9:
            sim.AdvanceTo(k * dt)
            progress(k * dt, T)
            k += 1
        sim.AdvanceTo(T)
        progress(T, T)
    return collect_result(loop, sim.get_context(), scenario, method, T, hindrance)


def collect_result(loop: ClosedLoop, ctx, scenario: Scenario, method: str, T: float,
                   hindrance: bool = True, free: tuple[float, float] | None = None) -> RunResult:
    """The :class:`RunResult` of a closed loop simulated to ``T`` in the root context ``ctx``
    (``free``: the undisturbed NV's (travel, cost), computed here if None and ``hindrance``)."""
    duration_s = None if T == scenario.sim.duration_s else T
    if not single_nv_program(scenario):
        return _collect_result_k(loop, ctx, scenario, method, T, hindrance, free)
    t, ego = _log(loop, ctx, "ego")
    _, nv = _log(loop, ctx, "nv")
    _, cmd = _log(loop, ctx, "command")
    _, nv_u = _log(loop, ctx, "nv_u")
    steps = loop.step_records(ctx)
    if free is None:
        free = (None, None)
        if hindrance:
            free = _free_nv(scenario if duration_s is None
                            else scenario.replace(sim={"duration_s": T}))
    metrics = compute_metrics(scenario, t, ego, nv, cmd[:, 0], *free)
    res = RunResult(scenario, method, metrics, t, ego, nv, cmd, nv_u[:, 0], steps,
                    safety=safety_measures(scenario, t, ego, nv))
    _, res.nv_status = _log(loop, ctx, "nv_status")
    if loop.plans is not None:
        ctrl = loop.ego_controller
        ctrl_ctx = ctrl.GetMyContextFromRoot(ctx)
        rec = loop.plans.assemble(loop.plans.GetMyContextFromRoot(ctx),
                                  ctrl.GetOutputPort("ego_plan").Eval(ctrl_ctx),
                                  ctrl.GetOutputPort("nv_plan").Eval(ctrl_ctx))
        res.plan_t, res.plan_alpha, res.ego_plans, res.nv_plans = (rec.t, rec.alpha, rec.ego,
                                                                  rec.nv)
        _, fixed_alpha = parse_method(method, scenario)
        if fixed_alpha is not None:  # nonadaptive, oracle, fixed:...: the weights it used
            res.plan_alpha[:] = fixed_alpha
    if method == "aimpc":
        res.alpha_t, res.alpha = _log(loop, ctx, "alpha")
        _, res.estimator_status = _log(loop, ctx, "estimator_status")
    else:
        # The weights the joint MIQP used (fixed) or none (cv/ca) at each step.
        _, fixed = parse_method(method, scenario)
        if fixed is not None:
            res.alpha_t = np.array([s.t for s in steps])
            res.alpha = np.tile(fixed, (len(steps), 1))
    return res


def _collect_result_k(loop: ClosedLoop, ctx, scenario: Scenario, method: str, T: float,
                      hindrance: bool, free) -> RunResult:
    """:func:`collect_result` of a K-NV loop (per-NV logs; see :class:`RunResult`)."""
    K = scenario.n_nv
    sfx = [""] + [f"_{i + 1}" for i in range(1, K)]
    t, ego = _log(loop, ctx, "ego")
    nvs = np.array([_log(loop, ctx, "nv" + x)[1] for x in sfx])
    nv_us = np.array([_log(loop, ctx, "nv_u" + x)[1][:, 0] for x in sfx])
    _, cmd = _log(loop, ctx, "command")
    steps = loop.step_records(ctx)
    if free is None:
        free = (None, None)
        if hindrance:
            free = free_nvs(scenario if T == scenario.sim.duration_s
                             else scenario.replace(sim={"duration_s": T}))
    metrics = compute_metrics_k(scenario, t, ego, nvs, cmd[:, 0], *free)
    res = RunResult(scenario, method, metrics, t, ego, nvs[0], cmd, nv_us[0], steps,
                    nvs=nvs, nv_us=nv_us)
    res.nv_statuses = tuple(_log(loop, ctx, "nv_status" + x)[1] for x in sfx)
    res.nv_status = res.nv_statuses[0]
    ctrl = loop.ego_controller
    ctrl_ctx = ctrl.GetMyContextFromRoot(ctx)
    rec = loop.plans.assemble(loop.plans.GetMyContextFromRoot(ctx),
                              ctrl.GetOutputPort("ego_plan").Eval(ctrl_ctx),
                              ctrl.GetOutputPort("nv_plan").Eval(ctrl_ctx))
    res.plan_t, res.plan_alpha, res.ego_plans, res.nv_plans = rec.t, rec.alpha, rec.ego, rec.nv
    weights = fixed_weights(method, scenario)
    if weights is not None:
        res.plan_alpha[:] = weights.reshape(-1)
    if method == "aimpc":
        logs = [_log(loop, ctx, "alpha" + x) for x in sfx]
        res.alpha_t = logs[0][0]
        res.alphas = np.array([a for _, a in logs])
        res.estimator_statuses = tuple(_log(loop, ctx, "estimator_status" + x)[1] for x in sfx)
        res.alpha, res.estimator_status = res.alphas[0], res.estimator_statuses[0]
    elif weights is not None:
        res.alpha_t = np.array([s.t for s in steps])
        res.alphas = np.repeat(weights[:, None, :], len(steps), axis=1)
        res.alpha = res.alphas[0]
    return res
