"""The closed loop as a Drake diagram (paper Fig. "simulation process flow of information").

    ego_plant --ego_state--> ego_controller, nv_controller, estimator
    nv_plant  --nv_state---> ego_controller, nv_controller, estimator
    estimator --alpha------> ego_controller            (aiMPC only)
    ego_controller --command--> ego_plant
    nv_controller  --u--------> nv_plant

``nv_controller`` is the paper's NV QCQP or, by ``scenario.nv_driver.model``, a driver the ego
did not model (IDM, aggressive, replay; :func:`nv_driver_system`).

With observation faults configured (``scenario.faults``, kinds ``obs_*``) an
``nv_observation_faults`` system sits between ``nv_plant`` and the two systems that observe the NV
(ego_controller, estimator); the NV controller and the plants keep the true state.

plus loggers: dense (``LOG_PERIOD_S``) for the plant states and commands, per sampling period for
alpha, solver statistics, NV and estimator status.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (ConstantVectorSource, LogVectorOutput, Multiplexer,
                                        VectorLogSink)

from .faults import OBS_KINDS
# METHODS, FIXED_PREFIX are re-exported here for callers that took them from the diagram.
from .methods import FIXED_PREFIX, METHODS, parse_method  # noqa: F401
from .params import Scenario
from .systems.ego_controller import AimpcController, single_nv_program
from .systems.ego_plant import EgoPlant
from .systems.estimator import NvWeightEstimator
from .systems.meshcat_view import MeshcatMergeView, check_meshcat_scenario
from .systems.nv_aggressive import NvAggressiveDriver
from .systems.nv_controller import NvQcqpController
from .systems.nv_idm import NvIdmDriver
from .systems.nv_replay import NvReplayDriver, replay_initial_state
from .systems.nv_plant import NvPlant
from .systems.observation_faults import NvObservationFaults
from .systems.record_logger import AbstractLogger, log_abstract_output
from .systems.plan_recorder import PlanRecorder

LOG_PERIOD_S = 0.05  # dense logging for collision checks, jerk and plots


@dataclass
class ClosedLoop:
    """The built diagram and handles to its parts."""

    diagram: Diagram
    scenario: Scenario
    method: str
    ego_plant: EgoPlant
    nv_plant: NvPlant
    ego_controller: AimpcController
    nv_controller: object  # NvQcqpController or a driver of nv_driver_system
    estimator: object | None
    loggers: dict[str, VectorLogSink]
    step_log: AbstractLogger | None = None  # the ego controller's step records
    plans: PlanRecorder | None = None  # each step's plans (None: a loop built without one)
    # All K NVs' systems, NV 1 first (nv_plant / nv_controller / estimator are NV 1's).
    nv_plants: tuple = ()
    nv_controllers: tuple = ()
    estimators: tuple = ()

    def step_records(self, context) -> tuple:
        """The ego controller's step records of the run in ``context`` (from ``step_log``)."""
        return self.step_log.records(context)

    def set_initial_states(self, context, x_ego, x_nv) -> None:
        """Set the plants' states in ``context`` (a context of :attr:`diagram`): the diagram is
        built once and re-run from other initial states without rebuilding.  The controllers'
        memory starts empty in every new context.  ``x_nv``: NV 1's state (3,) or all NVs'
        (K, 3)."""
        self.ego_plant.set_state(context, x_ego)
        x_nv = np.asarray(x_nv, float)
        if x_nv.ndim == 1:
            self.nv_plant.set_state(context, x_nv)
            return
        for plant, x in zip(self.nv_plants or (self.nv_plant,), x_nv):
            plant.set_state(context, x)


def initial_states(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(x_ego0, x_nv0) of a scenario: the plants' default states in the built diagram."""
    ini = scenario.initial
    x_ego = np.array([ini.ego_s0_m, ini.ego_v0_m_s, 0.0, float(scenario.road.ego_lane0), 0.0])
    if scenario.nv_driver.model == "replay":
        return x_ego, replay_initial_state(scenario)
    x_nv = np.array([ini.ego_s0_m + ini.nv_offset_m, ini.nv_v0_m_s, 0.0])
    return x_ego, x_nv


def nv_driver_system(scenario: Scenario, name: str = "nv_controller"):
    """The NV's driver selected by ``scenario.nv_driver.model``, named ``name`` (all have the
    ports of :class:`NvQcqpController`: inputs ``nv_state``, ``ego_state``; outputs ``u``,
    ``nv_status``)."""
    model = scenario.nv_driver.model
    if model == "qcqp":
        return NvQcqpController.from_scenario(scenario, name=name)
    if model == "idm":
        return NvIdmDriver.from_scenario(scenario, name=name)
    if model == "aggressive":
        return NvAggressiveDriver.from_scenario(scenario, name=name)
    if model == "replay":
        return NvReplayDriver.from_scenario(scenario, name=name)
    raise ValueError(f"nv_driver.model {model!r}: allowed qcqp, idm, aggressive, replay")


def fixed_weights(method: str, scenario: Scenario) -> np.ndarray | None:
    """The NV weights a fixed-weight method gives the joint MIQP, (K, 3) with NV 1 first
    (``oracle``: each NV's true ``q``; ``nonadaptive`` / ``fixed:``: the same for every NV),
    or None (``aimpc``, ``cv``, ``ca``)."""
    kind, alpha = parse_method(method, scenario)
    if alpha is None:
        return None
    specs = scenario.nv_specs()
    if method == "oracle":
        return np.array([np.asarray(n.q, float) for n in specs])
    return np.tile(alpha, (len(specs), 1))


def initial_nv_states(scenario: Scenario) -> np.ndarray:
    """Every NV's initial state [s, v, a], (K, 3), NV 1 first (= :func:`initial_states`' NV)."""
    _, x_nv1 = initial_states(scenario)
    s0 = scenario.initial.ego_s0_m
    rest = [[s0 + n.offset_m, n.v0_m_s, 0.0] for n in scenario.nv_specs()[1:]]
    return np.array([x_nv1, *rest], float)


def nv_system_name(base: str, i: int, scenario: Scenario) -> str:
    """``base`` for the single-NV loop (the paper's diagram keeps its names), else
    ``base_<i+1>`` (``nv_plant_1``, ``nv_plant_2``, ...)."""
    return base if single_nv_program(scenario) else f"{base}_{i + 1}"


def build_closed_loop(scenario: Scenario, method: str, backend: str = "auto",
                      time_limit_s: float | None = None, meshcat=None) -> ClosedLoop:
    """Build the closed-loop diagram for one method.

    ``method``: ``"aimpc"`` (joint MIQP with online-imputed NV weights), ``"nonadaptive"`` (joint
    MIQP, alpha fixed to equal weights), ``"oracle"`` (joint MIQP given the NV's true weights),
    ``"fixed:QS,QV,QA"`` (joint MIQP, those weights), ``"cv"`` / ``"ca"`` (constant-velocity /
    constant-acceleration NV prediction).  See :func:`parse_method`.  (``oracle`` uses
    ``nv_mpc.q``: the true weights only when ``nv_driver.model`` is ``qcqp``.)
    ``meshcat``: a ``pydrake.geometry.Meshcat`` to draw the run in
    (:class:`~aimpc_drake.systems.meshcat_view.MeshcatMergeView`), or None.

    K NVs (``scenario.nvs``): one NV plant, one NV controller (following its leader NV, see
    ``nv_leaders``) and, for aiMPC, one estimator per NV, named ``nv_plant_i`` etc.;
    multiplexers stack their states (and weights) into the ego controller's ``nv_state``
    (``alpha``) port.  Loggers: ``nv``, ``nv_u``, ``nv_status``, ``alpha``,
    ``estimator_status`` are NV 1's, ``nv_2``, ``nv_u_2``, ... the others'.
    """
    single = single_nv_program(scenario)
    specs = scenario.nv_specs()
    K = len(specs)
    if not single and scenario.nv_driver.model != "qcqp":
        raise ValueError(f"nv_driver.model = {scenario.nv_driver.model!r} with K = {K} NVs: "
                         "allowed qcqp (the other drivers move one NV only)")
    if meshcat is not None:
        check_meshcat_scenario(scenario)
    builder = DiagramBuilder()
    x_ego0, _ = initial_states(scenario)
    x_nv0 = initial_nv_states(scenario)
    ego = builder.AddSystem(EgoPlant(scenario.vehicle, x_ego0,
                                     exact=scenario.sim.exact_plants))
    nvs = [builder.AddSystem(NvPlant(scenario.vehicle, x_nv0[i],
                                     name=nv_system_name("nv_plant", i, scenario),
                                     exact=scenario.sim.exact_plants))
           for i in range(K)]
    ctrl = builder.AddSystem(AimpcController.from_scenario(
        scenario, method=method, backend=backend, time_limit_s=time_limit_s))
    if single:
        nvcs = [builder.AddSystem(nv_driver_system(scenario))]
    else:
        nvcs = [builder.AddSystem(NvQcqpController.from_scenario(scenario, nv=i))
                for i in range(K)]
    for i, nvc in enumerate(nvcs):
        nvc.set_name(nv_system_name("nv_controller", i, scenario))

    def stacked(ports, size: int, name: str):
        """One port for one NV; a Multiplexer stacking K of them (NV 1 first)."""
        if single:
            return ports[0]
        mux = builder.AddSystem(Multiplexer([size] * K))
        mux.set_name(name)
        for i, port in enumerate(ports):
            builder.Connect(port, mux.get_input_port(i))
        return mux.get_output_port(0)

    # What the ego observes of the NVs: the true states, or through the observation faults.
    nv_seen = [nv.GetOutputPort("state") for nv in nvs]
    obs = []
    if any(scenario.faults.rate(k) > 0 for k in OBS_KINDS):
        for i, nv in enumerate(nvs):
            o = builder.AddSystem(NvObservationFaults.from_scenario(
                scenario, name=nv_system_name("nv_observation_faults", i, scenario)))
            builder.Connect(nv.GetOutputPort("state"), o.GetInputPort("nv_state"))
            obs.append(o)
        nv_seen = [o.GetOutputPort("nv_observed") for o in obs]
        builder.Connect(stacked([o.GetOutputPort("obs_faults") for o in obs], len(OBS_KINDS),
                                "nv_obs_faults_mux"), ctrl.GetInputPort("obs_faults"))
    builder.Connect(ego.GetOutputPort("state"), ctrl.GetInputPort("ego_state"))
    builder.Connect(stacked(nv_seen, 3, "nv_states_mux"), ctrl.GetInputPort("nv_state"))
    builder.Connect(ctrl.GetOutputPort("command"), ego.GetInputPort("u"))
    leaders = scenario.nv_leaders()
    for i, (nv, nvc) in enumerate(zip(nvs, nvcs)):
        builder.Connect(ego.GetOutputPort("state"), nvc.GetInputPort("ego_state"))
        builder.Connect(nv.GetOutputPort("state"), nvc.GetInputPort("nv_state"))
        builder.Connect(nvc.GetOutputPort("u"), nv.GetInputPort("u"))
        if not single and leaders[i] >= 0:
            builder.Connect(nvs[leaders[i]].GetOutputPort("state"),
                            nvc.GetInputPort("leader_state"))

    estimators = []
    dt = scenario.dt_s
    loggers: dict[str, VectorLogSink] = {}
    weights = fixed_weights(method, scenario)
    if weights is not None and method != "nonadaptive":
        # oracle / fixed: the weights as a constant source (nonadaptive leaves the port
        # unconnected, which the controller reads as equal weights).
        src = builder.AddSystem(ConstantVectorSource(weights.reshape(-1)))
        src.set_name("fixed_nv_weights")
        builder.Connect(src.get_output_port(0), ctrl.GetInputPort("alpha"))
    alpha_port = None
    if method == "aimpc":
        for i in range(K):
            est = builder.AddSystem(NvWeightEstimator.from_scenario(
                scenario, nv=i, name=nv_system_name("nv_weight_estimator", i, scenario)))
            if obs:
                builder.Connect(obs[i].GetOutputPort("obs_faults"),
                                est.GetInputPort("obs_faults"))
            builder.Connect(ego.GetOutputPort("state"), est.GetInputPort("ego_state"))
            builder.Connect(nv_seen[i], est.GetInputPort("nv_state"))
            estimators.append(est)
        alpha_port = stacked([e.GetOutputPort("alpha") for e in estimators], 3, "nv_alpha_mux")
        builder.Connect(alpha_port, ctrl.GetInputPort("alpha"))
        for i, est in enumerate(estimators):
            suffix = "" if i == 0 else f"_{i + 1}"
            loggers["alpha" + suffix] = LogVectorOutput(est.GetOutputPort("alpha"), builder, dt)
            loggers["estimator_status" + suffix] = LogVectorOutput(
                est.GetOutputPort("estimator_status"), builder, dt)

    # Each MPC step's plans as they were at that step (and the alpha the step used).
    plans = builder.AddSystem(PlanRecorder(scenario.ego_mpc.N, dt, n_nv=K))
    plans.set_name("log_plans")
    builder.Connect(ctrl.GetOutputPort("ego_plan"), plans.GetInputPort("ego_plan"))
    builder.Connect(ctrl.GetOutputPort("nv_plan"), plans.GetInputPort("nv_plan"))
    if alpha_port is not None:
        builder.Connect(alpha_port, plans.GetInputPort("alpha"))
    if meshcat is not None:
        view = builder.AddSystem(MeshcatMergeView(meshcat, scenario, LOG_PERIOD_S))
        view.set_name("meshcat_view")
        builder.Connect(ego.GetOutputPort("state"), view.GetInputPort("ego_state"))
        builder.Connect(nvs[0].GetOutputPort("state"), view.GetInputPort("nv_state"))
        builder.Connect(ctrl.GetOutputPort("ego_plan"), view.GetInputPort("ego_plan"))
        builder.Connect(ctrl.GetOutputPort("nv_plan"), view.GetInputPort("nv_plan"))

    loggers["ego"] = LogVectorOutput(ego.GetOutputPort("state"), builder, LOG_PERIOD_S)
    for i, (nv, nvc) in enumerate(zip(nvs, nvcs)):
        suffix = "" if i == 0 else f"_{i + 1}"
        loggers["nv" + suffix] = LogVectorOutput(nv.GetOutputPort("state"), builder,
                                                 LOG_PERIOD_S)
        if i == 0:
            loggers["command"] = LogVectorOutput(ctrl.GetOutputPort("command"), builder,
                                                 LOG_PERIOD_S)
        loggers["nv_u" + suffix] = LogVectorOutput(nvc.GetOutputPort("u"), builder,
                                                   LOG_PERIOD_S)
    loggers["solver_stats"] = LogVectorOutput(ctrl.GetOutputPort("solver_stats"), builder, dt)
    for i, nvc in enumerate(nvcs):
        suffix = "" if i == 0 else f"_{i + 1}"
        loggers["nv_status" + suffix] = LogVectorOutput(nvc.GetOutputPort("nv_status"),
                                                        builder, dt)
    step_log = log_abstract_output(ctrl.GetOutputPort("step_record"), builder, dt,
                                   name="log_step_record")
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name(f"aimpc_closed_loop_{method.replace(':', '_').replace(',', '_')}")
    return ClosedLoop(diagram, scenario, method, ego, nvs[0], ctrl, nvcs[0],
                      estimators[0] if estimators else None, loggers, step_log, plans,
                      tuple(nvs), tuple(nvcs), tuple(estimators))
