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
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, VectorLogSink

from .faults import OBS_KINDS
# METHODS, FIXED_PREFIX are re-exported here for callers that took them from the diagram.
from .methods import FIXED_PREFIX, METHODS, parse_method  # noqa: F401
from .params import Scenario
from .systems.ego_controller import AimpcController
from .systems.ego_plant import EgoPlant
from .systems.estimator import NvWeightEstimator
from .systems.meshcat_view import MeshcatMergeView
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

    def step_records(self, context) -> tuple:
        """The ego controller's step records of the run in ``context`` (from ``step_log``)."""
        return self.step_log.records(context)

    def set_initial_states(self, context, x_ego, x_nv) -> None:
        """Set both plants' states in ``context`` (a context of :attr:`diagram`): the diagram is
        built once and re-run from other initial states without rebuilding.  The controllers'
        memory starts empty in every new context."""
        self.ego_plant.set_state(context, x_ego)
        self.nv_plant.set_state(context, x_nv)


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
    """
    _, fixed_alpha = parse_method(method, scenario)
    builder = DiagramBuilder()
    x_ego0, x_nv0 = initial_states(scenario)
    ego = builder.AddSystem(EgoPlant(scenario.vehicle, x_ego0))
    nv = builder.AddSystem(NvPlant(scenario.vehicle, x_nv0))
    ctrl = builder.AddSystem(AimpcController.from_scenario(
        scenario, method=method, backend=backend, time_limit_s=time_limit_s))
    nvc = builder.AddSystem(nv_driver_system(scenario))

    # What the ego observes of the NV: the true state, or through the observation faults.
    nv_seen = nv.GetOutputPort("state")
    obs = None
    if any(scenario.faults.rate(k) > 0 for k in OBS_KINDS):
        obs = builder.AddSystem(NvObservationFaults.from_scenario(scenario))
        builder.Connect(nv.GetOutputPort("state"), obs.GetInputPort("nv_state"))
        nv_seen = obs.GetOutputPort("nv_observed")
        builder.Connect(obs.GetOutputPort("obs_faults"), ctrl.GetInputPort("obs_faults"))
    builder.Connect(ego.GetOutputPort("state"), ctrl.GetInputPort("ego_state"))
    builder.Connect(nv_seen, ctrl.GetInputPort("nv_state"))
    builder.Connect(ctrl.GetOutputPort("command"), ego.GetInputPort("u"))
    builder.Connect(ego.GetOutputPort("state"), nvc.GetInputPort("ego_state"))
    builder.Connect(nv.GetOutputPort("state"), nvc.GetInputPort("nv_state"))
    builder.Connect(nvc.GetOutputPort("u"), nv.GetInputPort("u"))

    estimator = None
    dt = scenario.dt_s
    loggers: dict[str, VectorLogSink] = {}
    if fixed_alpha is not None and method != "nonadaptive":
        # oracle / fixed: the weights as a constant source (nonadaptive leaves the port
        # unconnected, which the controller reads as equal weights).
        weights = builder.AddSystem(ConstantVectorSource(fixed_alpha))
        weights.set_name("fixed_nv_weights")
        builder.Connect(weights.get_output_port(0), ctrl.GetInputPort("alpha"))
    if method == "aimpc":
        estimator = builder.AddSystem(NvWeightEstimator.from_scenario(scenario))
        if obs is not None:
            builder.Connect(obs.GetOutputPort("obs_faults"),
                            estimator.GetInputPort("obs_faults"))
        builder.Connect(ego.GetOutputPort("state"), estimator.GetInputPort("ego_state"))
        builder.Connect(nv_seen, estimator.GetInputPort("nv_state"))
        builder.Connect(estimator.GetOutputPort("alpha"), ctrl.GetInputPort("alpha"))
        loggers["alpha"] = LogVectorOutput(estimator.GetOutputPort("alpha"), builder, dt)
        loggers["estimator_status"] = LogVectorOutput(
            estimator.GetOutputPort("estimator_status"), builder, dt)

    # Each MPC step's plans as they were at that step (and the alpha the step used).
    plans = builder.AddSystem(PlanRecorder(scenario.ego_mpc.N, dt))
    plans.set_name("log_plans")
    builder.Connect(ctrl.GetOutputPort("ego_plan"), plans.GetInputPort("ego_plan"))
    builder.Connect(ctrl.GetOutputPort("nv_plan"), plans.GetInputPort("nv_plan"))
    if estimator is not None:
        builder.Connect(estimator.GetOutputPort("alpha"), plans.GetInputPort("alpha"))
    if meshcat is not None:
        view = builder.AddSystem(MeshcatMergeView(meshcat, scenario, LOG_PERIOD_S))
        view.set_name("meshcat_view")
        builder.Connect(ego.GetOutputPort("state"), view.GetInputPort("ego_state"))
        builder.Connect(nv.GetOutputPort("state"), view.GetInputPort("nv_state"))
        builder.Connect(ctrl.GetOutputPort("ego_plan"), view.GetInputPort("ego_plan"))
        builder.Connect(ctrl.GetOutputPort("nv_plan"), view.GetInputPort("nv_plan"))

    loggers["ego"] = LogVectorOutput(ego.GetOutputPort("state"), builder, LOG_PERIOD_S)
    loggers["nv"] = LogVectorOutput(nv.GetOutputPort("state"), builder, LOG_PERIOD_S)
    loggers["command"] = LogVectorOutput(ctrl.GetOutputPort("command"), builder, LOG_PERIOD_S)
    loggers["nv_u"] = LogVectorOutput(nvc.GetOutputPort("u"), builder, LOG_PERIOD_S)
    loggers["solver_stats"] = LogVectorOutput(ctrl.GetOutputPort("solver_stats"), builder, dt)
    loggers["nv_status"] = LogVectorOutput(nvc.GetOutputPort("nv_status"), builder, dt)
    step_log = log_abstract_output(ctrl.GetOutputPort("step_record"), builder, dt,
                                   name="log_step_record")
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name(f"aimpc_closed_loop_{method.replace(':', '_').replace(',', '_')}")
    return ClosedLoop(diagram, scenario, method, ego, nv, ctrl, nvc, estimator, loggers,
                      step_log, plans)
