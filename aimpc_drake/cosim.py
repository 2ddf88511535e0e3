"""The closed loop with SUMO driving the NV (``aimpc sumo``), run by Drake's Simulator.

    ego_plant --ego_state--> ego_controller, sumo (SumoCoSim), estimator
    sumo      --nv_state---> ego_controller, estimator
    estimator --alpha------> ego_controller            (aiMPC only)
    ego_controller --command--> ego_plant, sumo

The same ego, controller, estimator and loggers as :func:`aimpc_drake.diagram.build_closed_loop`;
the NV's plant and controller are replaced by :class:`~aimpc_drake.systems.sumo_cosim.SumoCoSim`.
The result is a :class:`~aimpc_drake.simulate.RunResult` (the same metrics and JSON as
``aimpc run``) plus SUMO's collision count and its SSM device's measures.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from .diagram import LOG_PERIOD_S, ClosedLoop, initial_states
from .methods import METHODS
from .metrics import compute_metrics
from .params import SUMO_DURATION_MAX_S, SUMO_NV_MODELS, Scenario
from .safety_measures import safety_measures
from .simulate import RunResult
from .systems.ego_controller import AimpcController
from .systems.ego_plant import EgoPlant
from .systems.estimator import NvWeightEstimator
from .systems.record_logger import log_abstract_output
from .systems.sumo_cosim import SumoCoSim


def build_sumo_loop(scenario: Scenario, method: str, nv_model: str = "krauss",
                    backend: str = "auto", time_limit_s: float | None = None,
                    ssm_file: str | Path | None = None) -> ClosedLoop:
    """The closed-loop diagram with SUMO as the NV (``nv_controller`` and ``nv_plant`` are
    both the :class:`SumoCoSim`)."""
    if method not in METHODS:
        raise ValueError(f"method {method!r}: allowed {', '.join(METHODS)}")
    if nv_model not in SUMO_NV_MODELS:
        raise ValueError(f"--nv-model {nv_model!r}: allowed for sumo {', '.join(SUMO_NV_MODELS)}")
    if scenario.faults.active:
        raise ValueError("faults are not supported with SUMO (use aimpc run)")
    builder = DiagramBuilder()
    x_ego0, _ = initial_states(scenario)
    ego = builder.AddSystem(EgoPlant(scenario.vehicle, x_ego0,
                                     exact=scenario.sim.exact_plants))
    ctrl = builder.AddSystem(AimpcController.from_scenario(
        scenario, method=method, backend=backend, time_limit_s=time_limit_s))
    sumo = builder.AddSystem(SumoCoSim.from_scenario(scenario, nv_model, ssm_file=ssm_file))
    nv_out = sumo.GetOutputPort("nv_state")
    builder.Connect(ego.GetOutputPort("state"), ctrl.GetInputPort("ego_state"))
    builder.Connect(nv_out, ctrl.GetInputPort("nv_state"))
    builder.Connect(ctrl.GetOutputPort("command"), ego.GetInputPort("u"))
    builder.Connect(ego.GetOutputPort("state"), sumo.GetInputPort("ego_state"))
    builder.Connect(ctrl.GetOutputPort("command"), sumo.GetInputPort("ego_command"))
    dt = scenario.dt_s
    loggers = {}
    estimator = None
    if method == "aimpc":
        estimator = builder.AddSystem(NvWeightEstimator.from_scenario(scenario))
        builder.Connect(ego.GetOutputPort("state"), estimator.GetInputPort("ego_state"))
        builder.Connect(nv_out, estimator.GetInputPort("nv_state"))
        builder.Connect(estimator.GetOutputPort("alpha"), ctrl.GetInputPort("alpha"))
        loggers["alpha"] = LogVectorOutput(estimator.GetOutputPort("alpha"), builder, dt)
        loggers["estimator_status"] = LogVectorOutput(
            estimator.GetOutputPort("estimator_status"), builder, dt)
    loggers["ego"] = LogVectorOutput(ego.GetOutputPort("state"), builder, LOG_PERIOD_S)
    loggers["nv"] = LogVectorOutput(nv_out, builder, LOG_PERIOD_S)
    loggers["command"] = LogVectorOutput(ctrl.GetOutputPort("command"), builder, LOG_PERIOD_S)
    loggers["solver_stats"] = LogVectorOutput(ctrl.GetOutputPort("solver_stats"), builder, dt)
    loggers["nv_status"] = LogVectorOutput(sumo.GetOutputPort("nv_status"), builder, dt)
    loggers["sumo_stats"] = LogVectorOutput(sumo.GetOutputPort("sumo_stats"), builder,
                                            scenario.sumo.step_s)
    step_log = log_abstract_output(ctrl.GetOutputPort("step_record"), builder, dt,
                                   name="log_step_record")
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name(f"aimpc_sumo_{method}_{nv_model}")
    return ClosedLoop(diagram, scenario, method, ego, sumo, ctrl, sumo, estimator, loggers,
                      step_log)


def parse_ssm(path: str | Path) -> dict:
    """SUMO's SSM device output for the ego-NV pair: min TTC [s], max DRAC [m/s^2], min PET
    [s] over its conflicts (None where SUMO recorded no value) and the number of conflicts."""
    out = {"conflicts": 0, "min_ttc_s": None, "max_drac_m_s2": None, "pet_s": None}
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError):
        return out

    def value(el):
        try:
            v = float(el.get("value"))
        except (TypeError, ValueError):
            return None
        return v if np.isfinite(v) else None

    for c in root.iter("conflict"):
        if {c.get("ego"), c.get("foe")} != {"ego", "nv"}:
            continue
        out["conflicts"] += 1
        for tag, key, better in (("minTTC", "min_ttc_s", min), ("maxDRAC", "max_drac_m_s2", max),
                                 ("PET", "pet_s", min)):
            for el in c.iter(tag):
                v = value(el)
                if v is not None:
                    out[key] = v if out[key] is None else better(out[key], v)
    return out


def simulate_with_sumo(diagram, sumo: SumoCoSim, duration_s: float, setup=None) -> Simulator:
    """Run ``diagram`` (which contains ``sumo``) for ``duration_s`` and always close SUMO, which
    writes its SSM file; ``setup(context)`` may set initial states first."""
    sim = Simulator(diagram)
    if setup is not None:
        setup(sim.get_mutable_context())
    try:
        sim.Initialize()
        sim.AdvanceTo(duration_s)
    finally:
        sumo.close()
    return sim


def _free_travel(scenario: Scenario, nv_model: str, duration_s: float) -> float:
    """The SUMO NV's travel with no ego in the network (for the hindrance)."""
    builder = DiagramBuilder()
    sumo = builder.AddSystem(SumoCoSim.from_scenario(scenario, nv_model, with_ego=False))
    log = LogVectorOutput(sumo.GetOutputPort("nv_state"), builder, LOG_PERIOD_S)
    sim = simulate_with_sumo(builder.Build(), sumo, duration_s)
    data = log.FindLog(sim.get_context()).data()
    return float(data[0, -1] - data[0, 0])


def run_sumo(scenario: Scenario, method: str, nv_model: str = "krauss", backend: str = "auto",
             time_limit_s: float | None = None, duration_s: float | None = None,
             hindrance: bool = True) -> RunResult:
    """One co-simulated merge; ``RunResult.sumo`` holds SUMO's collision count and SSM."""
    T = scenario.sim.duration_s if duration_s is None else float(duration_s)
    if not 0 < T <= SUMO_DURATION_MAX_S:
        raise ValueError(f"duration {T!r} is out of range for sumo: allowed (0, "
                         f"{SUMO_DURATION_MAX_S:g}] s")
    with tempfile.TemporaryDirectory(prefix="aimpc_ssm_") as tmp:
        ssm_file = Path(tmp) / "ssm.xml"
        loop = build_sumo_loop(scenario, method, nv_model, backend, time_limit_s, ssm_file)
        sim = simulate_with_sumo(loop.diagram, loop.nv_plant, T)
        ssm = parse_ssm(ssm_file)
    ctx = sim.get_context()

    def log(name):
        lg = loop.loggers[name].FindLog(ctx)
        return lg.sample_times().copy(), lg.data().T.copy()

    t, ego = log("ego")
    _, nv = log("nv")
    _, cmd = log("command")
    _, stats = log("sumo_stats")
    steps = loop.step_records(ctx)
    free = _free_travel(scenario, nv_model, T) if hindrance else None
    metrics = compute_metrics(scenario, t, ego, nv, cmd[:, 0], free, None)
    res = RunResult(scenario, method, metrics, t, ego, nv, cmd, nv[:, 2], steps,
                    safety=safety_measures(scenario, t, ego, nv))
    _, res.nv_status = log("nv_status")
    if method == "aimpc":
        res.alpha_t, res.alpha = log("alpha")
        _, res.estimator_status = log("estimator_status")
    elif method == "nonadaptive":
        res.alpha_t = np.array([s.t for s in steps])
        res.alpha = np.full((len(steps), 3), 1.0 / 3.0)
    final = stats[-1] if len(stats) else np.zeros(2)
    res.sumo = {"nv_model": nv_model, "collisions": int(final[0]), "steps": int(final[1]),
                "step_s": scenario.sumo.step_s, "ssm": ssm}
    return res
