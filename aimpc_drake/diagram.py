"""The closed loop as a Drake diagram (paper Fig. "simulation process flow of information").

One builder, :func:`build_closed_loop`, for K = 1..6 NVs and every NV driver::

    ego_plant --state--> ego_controller.ego_state, nv_controller_i.ego_state,
                         nv_weight_estimator_i.ego_state
    nv_plant_i --state--> nv_controller_i.nv_state, (nv_observation_faults_i) ->
                          nv_states_mux -> ego_controller.nv_state (3K),
                          nv_weight_estimator_i.nv_state
    nv_plant_j --state--> nv_controller_i.leader_state      (j: the NV before i in its lane)
    nv_weight_estimator_i.alpha --> nv_alpha_mux --> ego_controller.alpha (3K, aiMPC only)
    ego_controller.command --> ego_plant.u;  nv_controller_i.u --> nv_plant_i.u

``nv_controller_i`` is the paper's NV QCQP or, by NV i's ``model`` (default
``scenario.nv_driver.model``), a driver the ego did not model (IDM, aggressive, replay;
:func:`nv_driver_system`); traffic may mix them.  With SUMO (``sumo=``) one
:class:`~aimpc_drake.systems.sumo_cosim.SumoCoSim` is both NV 1's plant and its driver (it also
reads the ego's command).  The method -> weights rule is :mod:`aimpc_drake.methods`': aiMPC has
one estimator per NV on the controller's ``alpha`` port; a fixed-weight method gives the
controller its weights as a parameter; cv / ca use none.

With observation faults (``scenario.faults``, kinds ``obs_*``) an ``nv_observation_faults_i``
sits between NV i and the two systems that observe it (ego controller, estimator); the NV
drivers and the plants keep the true states.

Loggers: dense (``LOG_PERIOD_S``) ``ego``, ``command``, ``nv_i``, ``nv_u_i``; per sampling period
``solver_stats``, ``nv_status_i`` and (aiMPC) ``alpha_i``, ``estimator_status_i``; the
controller's step records and each step's plans (``log_plans``).  ``i`` = 1..K.  The dense logs
of an exact plant (``sim.exact_plants``, the default) and of the command it holds are
:class:`~aimpc_drake.systems.flow_log.FlowLog` readers: the plant's step starts are logged at
its input's period (``log_ego_flow``, ``log_nv_i_flow``) and the samples computed from them when
read, the values a ``VectorLogSink`` at ``LOG_PERIOD_S`` logs, without the Simulator's steps at
that period; with integrated plants they are ``VectorLogSink``s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (ConstantVectorSource, Demultiplexer, LogVectorOutput,
                                        Multiplexer, VectorLogSink)

from .faults import OBS_KINDS
from .methods import CONTINGENCY, ORACLE_TRACKING, fixed_weights, parse_method
from .params import SUMO_NV_MODELS, Scenario
from .systems.ego_controller import AimpcController
from .systems.ego_plant import EgoPlant
from .systems.estimator import NvWeightEstimator
from .systems.flow_log import FlowLog
from .systems.meshcat_view import MeshcatMergeView
from .systems.nv_aggressive import NvAggressiveDriver
from .systems.nv_controller import NvQcqpController
from .systems.nv_idm import NvIdmDriver
from .systems.nv_replay import NvReplayDriver, replay_initial_state
from .systems.nv_plant import NvPlant
from .systems.observation_faults import NvObservationFaults
from .systems.plan_recorder import PlanRecorder
from .systems.record_logger import AbstractLogger, log_abstract_output
from .systems.sumo_cosim import SumoCoSim
from .systems.sumo_traffic import SumoTrafficCoSim, check_flow

LOG_PERIOD_S = 0.05  # dense logging for collision checks, jerk and plots

# Where the ego is put for the undisturbed-NV reference run: far away in a lane the keep-out
# ellipse never reaches.
FAR_EGO = np.array([-1e4, 0.0, 0.0, -10.0, 0.0])


@dataclass(frozen=True)
class SumoNv:
    """The NVs driven by SUMO: its car-following model, where SUMO writes its SSM output and,
    with ``flow_veh_h``, SUMO's own traffic of that many cars per hour and main lane, of which
    the K NVs are the observed slots (:mod:`aimpc_drake.systems.sumo_traffic`); without it
    SUMO drives NV 1 alone."""

    nv_model: str = "krauss"
    ssm_file: str | Path | None = None
    flow_veh_h: float | None = None

    def __post_init__(self) -> None:
        if self.nv_model not in SUMO_NV_MODELS:
            raise ValueError(f"--nv-model {self.nv_model!r}: allowed for sumo "
                             f"{', '.join(SUMO_NV_MODELS)}")
        if self.flow_veh_h is not None:
            check_flow(self.flow_veh_h)


@dataclass
class ClosedLoop:
    """The built diagram and handles to its parts (per-NV tuples NV 1 first)."""

    diagram: Diagram
    scenario: Scenario
    method: str
    ego_plant: EgoPlant
    ego_controller: AimpcController
    loggers: dict[str, VectorLogSink]   # or a FlowLog reader (the same FindLog interface)
    step_log: AbstractLogger
    plans: PlanRecorder
    nv_plants: tuple = ()        # NvPlant, or the SumoCoSim
    nv_controllers: tuple = ()   # NvQcqpController or another driver, or the SumoCoSim
    estimators: tuple = ()       # aiMPC only
    sumo: SumoCoSim | None = None
    meshcat_view: MeshcatMergeView | None = field(default=None)

    @property
    def n_nv(self) -> int:
        return len(self.nv_plants)

    def step_records(self, context) -> tuple:
        """The ego controller's step records of the run in ``context`` (from ``step_log``)."""
        return self.step_log.records(context)

    def set_initial_states(self, context, x_ego, x_nv) -> None:
        """Set the plants' states in ``context`` (a context of :attr:`diagram`): the diagram is
        built once and re-run from other initial states without rebuilding.  The controllers'
        memory starts empty in every new context.  ``x_nv``: (K, 3), NV 1 first."""
        self.ego_plant.set_state(context, x_ego)
        x_nv = np.asarray(x_nv, float).reshape(-1, 3)
        if len(x_nv) != self.n_nv:
            raise ValueError(f"x_nv: {len(x_nv)} NV states for {self.n_nv} NVs")
        for plant, x in zip(self.nv_plants, x_nv):
            plant.set_state(context, x)

    def set_nv_weights(self, context, weights) -> None:
        """Set the NVs' true weights in ``context`` like their initial states (``weights``:
        (K, 3), NV 1 first; :func:`set_nv_weights`)."""
        set_nv_weights(self.nv_controllers, context, weights)


def reweighable(scenario: Scenario, i: int) -> bool:
    """Whether NV ``i``'s true weights are a per-run value of a built diagram
    (:meth:`NvQcqpController.set_weights`): a QCQP driver without a switch."""
    return scenario.nv_models()[i] == "qcqp" and scenario.nvs[i].switch is None


def set_nv_weights(drivers, context, weights) -> None:
    """Write each QCQP NV's weights (``weights`` (K, 3), NV 1 first) into ``context`` (a root
    context of the drivers' diagram): the nature state its updates solve with.  Drivers
    without weights (IDM, rule, replay, SUMO) and NVs with a switch are left as built."""
    weights = np.asarray(weights, float).reshape(-1, 3)
    if len(weights) != len(drivers):
        raise ValueError(f"weights: {len(weights)} NVs' weights for {len(drivers)} NVs")
    for drv, q in zip(drivers, weights):
        if isinstance(drv, NvQcqpController) and drv.switch is None:
            drv.set_weights(context, q)


def initial_ego_state(scenario: Scenario) -> np.ndarray:
    """The ego's initial state [s, v, a, l, r_l]."""
    ini = scenario.initial
    return np.array([ini.ego_s0_m, ini.ego_v0_m_s, 0.0, float(scenario.road.ego_lane0), 0.0])


def initial_nv_states(scenario: Scenario) -> np.ndarray:
    """Every NV's initial state [s, v, a], (K, 3), NV 1 first (a replayed NV 1 starts at its
    recording's first speed and acceleration)."""
    s0 = scenario.initial.ego_s0_m
    x = np.array([[s0 + n.offset_m, n.v0_m_s, 0.0] for n in scenario.nvs], float)
    for i, model in enumerate(scenario.nv_models()):
        if model == "replay":
            x[i] = replay_initial_state(scenario, i)
    return x


def nv_driver_system(scenario: Scenario, i: int = 0, name: str | None = None):
    """NV ``i``'s driver selected by ``scenario.nv_models()[i]`` (its ``model``, else
    ``nv_driver.model``; all have the ports of :class:`NvQcqpController`: inputs ``nv_state``,
    ``ego_state`` and, for a follower, ``leader_state``; outputs ``u``, ``nv_status``), named
    ``name`` (default ``nv_controller_<i+1>``)."""
    model = scenario.nv_models()[i]
    name = name or f"nv_controller_{i + 1}"
    if model == "qcqp":
        return NvQcqpController.from_scenario(scenario, nv=i, name=name)
    if model == "idm":
        return NvIdmDriver.from_scenario(scenario, nv=i, name=name)
    if model == "aggressive":
        return NvAggressiveDriver.from_scenario(scenario, nv=i, name=name)
    if model == "replay":
        return NvReplayDriver.from_scenario(scenario, nv=i, name=name)
    raise ValueError(f"nv_driver.model {model!r}: allowed qcqp, idm, aggressive, replay")


def _add_nvs(builder: DiagramBuilder, scenario: Scenario, ego_port, sumo: SumoNv | None,
             with_ego: bool = True):
    """The K NVs (plants and drivers, leaders connected) or SUMO's NV, driven against
    ``ego_port`` (the ego's state).  Returns (plants, drivers, state ports, command ports,
    status ports, the SumoCoSim or None)."""
    if sumo is not None and sumo.flow_veh_h is not None:
        if not with_ego:
            raise ValueError("SUMO traffic has no undisturbed run (its NVs are slots)")
        co = builder.AddSystem(SumoTrafficCoSim.from_scenario(scenario, sumo.flow_veh_h,
                                                              sumo.nv_model,
                                                              ssm_file=sumo.ssm_file))
        builder.Connect(ego_port, co.GetInputPort("ego_state"))
        K = scenario.n_nv
        return ((co,) * K, (co,) * K,
                [co.GetOutputPort(f"nv_state_{i + 1}") for i in range(K)], [None] * K,
                [co.GetOutputPort(f"nv_status_{i + 1}") for i in range(K)], co)
    if sumo is not None:
        if scenario.n_nv > 1:
            raise ValueError(f"sumo drives one NV; this scenario has K = {scenario.n_nv}")
        co = builder.AddSystem(SumoCoSim.from_scenario(scenario, sumo.nv_model,
                                                       ssm_file=sumo.ssm_file,
                                                       with_ego=with_ego))
        if with_ego:
            builder.Connect(ego_port, co.GetInputPort("ego_state"))
        state = co.GetOutputPort("nv_state")
        # SUMO's NV has no command port: its acceleration is its command's effect.
        return (co,), (co,), [state], [None], [co.GetOutputPort("nv_status")], co
    x0 = initial_nv_states(scenario)
    drivers = [nv_driver_system(scenario, i) for i in range(scenario.n_nv)]
    # Each plant's input is its driver's state output: it changes only at the driver's period.
    plants = tuple(builder.AddSystem(NvPlant(scenario.vehicle, x0[i], name=f"nv_plant_{i + 1}",
                                             exact=scenario.sim.exact_plants,
                                             input_period_s=drivers[i].period_s))
                   for i in range(scenario.n_nv))
    drivers = tuple(builder.AddSystem(d) for d in drivers)
    for plant, drv in zip(plants, drivers):
        builder.Connect(ego_port, drv.GetInputPort("ego_state"))
        builder.Connect(plant.GetOutputPort("state"), drv.GetInputPort("nv_state"))
        builder.Connect(drv.GetOutputPort("u"), plant.GetInputPort("u"))
    for i, lead in enumerate(scenario.nv_leaders()):
        if lead >= 0:
            builder.Connect(plants[lead].GetOutputPort("state"),
                            drivers[i].GetInputPort("leader_state"))
    return (plants, drivers, [p.GetOutputPort("state") for p in plants],
            [d.GetOutputPort("u") for d in drivers],
            [d.GetOutputPort("nv_status") for d in drivers], None)


def _dense_logs(builder: DiagramBuilder, plant, state_port, input_port, name: str):
    """The dense (``LOG_PERIOD_S``) logs of a plant's state and of the port feeding its input
    (None: no input log): computed from the plant's step starts after the run (:class:`FlowLog`,
    the same samples without the Simulator's steps at ``LOG_PERIOD_S``) when the plant is exact
    with an input period, else Drake ``VectorLogSink``s."""
    if FlowLog.applies(plant):
        flow = FlowLog(plant, builder, LOG_PERIOD_S, f"log_{name}_flow")
        return flow.state(), (flow.input() if input_port is not None else None)
    return (LogVectorOutput(state_port, builder, LOG_PERIOD_S),
            LogVectorOutput(input_port, builder, LOG_PERIOD_S) if input_port is not None
            else None)


def _stacked(builder: DiagramBuilder, ports, size: int, name: str):
    """The ports stacked NV 1 first by a Multiplexer named ``name``."""
    mux = builder.AddSystem(Multiplexer([size] * len(ports)))
    mux.set_name(name)
    for i, port in enumerate(ports):
        builder.Connect(port, mux.get_input_port(i))
    return mux.get_output_port(0)


def check_loop(scenario: Scenario, method: str, sumo: SumoNv | None = None
               ) -> np.ndarray | None:
    """Every refusal of :func:`build_closed_loop` (one-line ``ValueError``), without building
    anything: a caller checks before it starts something expensive (a Meshcat server).
    Returns the method's fixed NV weights (:func:`methods.fixed_weights`, None if it has none)."""
    parse_method(method)
    weights = fixed_weights(method, scenario, true_weights=sumo is None)
    if sumo is not None:
        if scenario.faults.active:
            raise ValueError("faults are not supported with SUMO (use aimpc run)")
        if scenario.n_nv > 1 and sumo.flow_veh_h is None:
            raise ValueError(f"sumo drives one NV; this scenario has K = {scenario.n_nv} "
                             f"(SUMO traffic: --flow)")
        if sumo.flow_veh_h is not None and method == CONTINGENCY:
            raise ValueError("method contingency keeps a residual window per NV slot, which a "
                             "new car in the slot would inherit: not supported with --flow")
        if sumo.flow_veh_h is not None and any(n.lane != scenario.road.nv_lane
                                               for n in scenario.nvs):
            raise ValueError("SUMO traffic: every NV slot is a target-lane car (lane "
                             f"{scenario.road.nv_lane})")
    if any(n.switch is not None for n in scenario.nvs) and sumo is not None:
        raise ValueError("nv_switch is not supported with SUMO (SUMO drives the NV; use "
                         "aimpc run)")
    if method == CONTINGENCY and scenario.contingency.shared_steps > scenario.ego_mpc.N:
        # Checked for this method only: a scenario that never runs contingency may have a
        # horizon shorter than the default shared steps.
        raise ValueError(f"contingency.shared_steps = {scenario.contingency.shared_steps}: "
                         f"at most the horizon ego_mpc.N = {scenario.ego_mpc.N}")
    if method == CONTINGENCY and scenario.ego_mpc.actuator_lag_s > 0:
        raise ValueError("method contingency: ego_mpc.actuator_lag_s > 0 is not supported (its "
                         "branch MIQPs carry no lagged way-out bound); use another method")
    others = [m for m in scenario.nv_models() if m != "qcqp"]
    if method == ORACLE_TRACKING and (sumo is not None or others):
        driver = "SUMO" if sumo is not None else repr(others[0])
        raise ValueError(f"method {ORACLE_TRACKING}: needs QCQP NV drivers (their true "
                         f"weights); the NV driver is {driver}")
    return weights


def build_closed_loop(scenario: Scenario, method: str, backend: str = "auto",
                      time_limit_s: float | None = None, meshcat=None,
                      sumo: SumoNv | None = None) -> ClosedLoop:
    """Build the closed-loop diagram for one method (:mod:`aimpc_drake.methods`: ``aimpc``,
    ``nonadaptive``, ``oracle``, ``fixed:QS,QV,QA``, ``cv``, ``ca``).

    ``meshcat``: a ``pydrake.geometry.Meshcat`` to draw the run in
    (:class:`~aimpc_drake.systems.meshcat_view.MeshcatMergeView`), or None; ``sumo``: NV 1
    driven by SUMO (:class:`SumoNv`) instead of ``scenario.nv_driver``.  Bad combinations
    (``oracle`` against a driver without true weights, faults with SUMO, ...) raise a
    one-line ``ValueError`` before anything is built.
    """
    weights = check_loop(scenario, method, sumo)
    K = scenario.n_nv
    builder = DiagramBuilder()
    ctrl = AimpcController.from_scenario(scenario, method=method, nv_weights=weights,
                                         backend=backend, time_limit_s=time_limit_s,
                                         name="ego_controller")
    # The plant's input is the controller's command, which changes only at its period.
    ego = builder.AddSystem(EgoPlant(scenario.vehicle, initial_ego_state(scenario),
                                     name="ego_plant", exact=scenario.sim.exact_plants,
                                     actuator_lag_s=scenario.sim.ego_actuator_lag_s,
                                     input_period_s=ctrl.period_s))
    ego_state = ego.GetOutputPort("state")
    builder.AddSystem(ctrl)
    plants, drivers, nv_true, nv_u, nv_status, co = _add_nvs(builder, scenario, ego_state, sumo)
    if co is not None:
        builder.Connect(ctrl.GetOutputPort("command"), co.GetInputPort("ego_command"))
    traffic = isinstance(co, SumoTrafficCoSim)
    if traffic:   # which car each slot holds: a new car re-fixes the slot's references
        builder.Connect(co.GetOutputPort("nv_identity"), ctrl.GetInputPort("nv_identity"))

    # What the ego observes of the NVs: the true states, or through the observation faults.
    nv_seen, obs = list(nv_true), []
    if any(scenario.faults.rate(k) > 0 for k in OBS_KINDS):
        for i, port in enumerate(nv_true):
            o = builder.AddSystem(NvObservationFaults.from_scenario(
                scenario, name=f"nv_observation_faults_{i + 1}"))
            builder.Connect(port, o.GetInputPort("nv_state"))
            obs.append(o)
        nv_seen = [o.GetOutputPort("nv_observed") for o in obs]
        builder.Connect(_stacked(builder, [o.GetOutputPort("obs_faults") for o in obs],
                                 len(OBS_KINDS), "nv_obs_faults_mux"),
                        ctrl.GetInputPort("obs_faults"))
    builder.Connect(ego_state, ctrl.GetInputPort("ego_state"))
    builder.Connect(_stacked(builder, nv_seen, 3, "nv_states_mux"),
                    ctrl.GetInputPort("nv_state"))
    builder.Connect(ctrl.GetOutputPort("command"), ego.GetInputPort("u"))

    dt = scenario.dt_s
    loggers: dict[str, VectorLogSink] = {}
    estimators, alpha_port = [], None
    if method == ORACLE_TRACKING:
        # Each NV's true current weights: q_s, q_v, q_a of its driver's nv_nature.
        picks = []
        for i, drv in enumerate(drivers):
            pick = builder.AddSystem(Demultiplexer([3, 3]))   # (a gain would give 0 NaN = NaN)
            pick.set_name(f"nv_true_weights_{i + 1}")
            builder.Connect(drv.GetOutputPort("nv_nature"), pick.get_input_port(0))
            picks.append(pick.get_output_port(0))
        alpha_port = _stacked(builder, picks, 3, "nv_alpha_mux")
        builder.Connect(alpha_port, ctrl.GetInputPort("alpha"))
    elif ctrl.adaptive:
        for i in range(K):
            est = builder.AddSystem(NvWeightEstimator.from_scenario(scenario, nv=i))
            if obs:
                builder.Connect(obs[i].GetOutputPort("obs_faults"),
                                est.GetInputPort("obs_faults"))
            builder.Connect(ego_state, est.GetInputPort("ego_state"))
            builder.Connect(nv_seen[i], est.GetInputPort("nv_state"))
            if traffic:
                builder.Connect(co.GetOutputPort(f"nv_identity_{i + 1}"),
                                est.GetInputPort("nv_identity"))
            estimators.append(est)
            loggers[f"alpha_{i + 1}"] = LogVectorOutput(est.GetOutputPort("alpha"), builder, dt)
            loggers[f"estimator_status_{i + 1}"] = LogVectorOutput(
                est.GetOutputPort("estimator_status"), builder, dt)
        alpha_port = _stacked(builder, [e.GetOutputPort("alpha") for e in estimators], 3,
                              "nv_alpha_mux")
        builder.Connect(alpha_port, ctrl.GetInputPort("alpha"))
    elif weights is not None:
        # The weights the MIQP uses, on a port, for the plan recorder (and a composer's view).
        src = builder.AddSystem(ConstantVectorSource(weights.reshape(-1)))
        src.set_name("fixed_nv_weights")
        alpha_port = src.get_output_port(0)

    # Each MPC step's plans as they were at that step (and the weights the step used).
    plans = builder.AddSystem(PlanRecorder(scenario.ego_mpc.N, dt, n_nv=K,
                                           name="log_plans"))
    builder.Connect(ctrl.GetOutputPort("ego_plan"), plans.GetInputPort("ego_plan"))
    builder.Connect(ctrl.GetOutputPort("nv_plan"), plans.GetInputPort("nv_plan"))
    if alpha_port is not None:
        builder.Connect(alpha_port, plans.GetInputPort("alpha"))
    view = None
    if meshcat is not None:
        view = builder.AddSystem(MeshcatMergeView(meshcat, scenario, LOG_PERIOD_S,
                                                  name="meshcat_view"))
        builder.Connect(ego_state, view.GetInputPort("ego_state"))
        builder.Connect(_stacked(builder, nv_true, 3, "meshcat_nv_mux"),
                        view.GetInputPort("nv_state"))
        builder.Connect(ctrl.GetOutputPort("ego_plan"), view.GetInputPort("ego_plan"))
        builder.Connect(ctrl.GetOutputPort("nv_plan"), view.GetInputPort("nv_plan"))

    loggers["ego"], loggers["command"] = _dense_logs(builder, ego, ego_state,
                                                     ctrl.GetOutputPort("command"), "ego")
    for i in range(len(nv_true)):
        loggers[f"nv_{i + 1}"], u_log = _dense_logs(builder, plants[i], nv_true[i], nv_u[i],
                                                    f"nv_{i + 1}")
        if u_log is not None:
            loggers[f"nv_u_{i + 1}"] = u_log
        loggers[f"nv_status_{i + 1}"] = LogVectorOutput(nv_status[i], builder, dt)
    loggers["solver_stats"] = LogVectorOutput(ctrl.GetOutputPort("solver_stats"), builder, dt)
    for i, drv in enumerate(drivers):
        if drv.HasOutputPort("nv_nature") and (scenario.nvs[i].switch is not None
                                               or method == ORACLE_TRACKING):
            # the NV's true nature at each sampling instant (it changes only with a switch)
            loggers[f"nv_nature_{i + 1}"] = LogVectorOutput(drv.GetOutputPort("nv_nature"),
                                                            builder, dt)
    if co is not None:
        loggers["sumo_stats"] = LogVectorOutput(co.GetOutputPort("sumo_stats"), builder,
                                                scenario.sumo.step_s)
    if traffic:
        loggers["nv_identity"] = LogVectorOutput(co.GetOutputPort("nv_identity"), builder,
                                                 LOG_PERIOD_S)
    step_log = log_abstract_output(ctrl.GetOutputPort("step_record"), builder, dt,
                                   name="log_step_record")
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")
    diagram = builder.Build()
    label = method.replace(":", "_").replace(",", "_")
    diagram.set_name(f"aimpc_closed_loop_{label}" if co is None
                     else f"aimpc_sumo_{label}_{sumo.nv_model}"
                     + ("_flow" if traffic else ""))
    return ClosedLoop(diagram, scenario, method, ego, ctrl, loggers, step_log, plans,
                      tuple(plants), tuple(drivers), tuple(estimators), co, view)


def build_free_nvs(scenario: Scenario, sumo: SumoNv | None = None):
    """The undisturbed-NVs diagram: every NV and its driver (followers still follow their
    leaders) with the ego held far away (SUMO: no ego in the network).  Returns (diagram,
    NV plants, loggers (K, NV 1 first), the SumoCoSim or None, the NV drivers)."""
    builder = DiagramBuilder()
    far = builder.AddSystem(ConstantVectorSource(FAR_EGO))
    far.set_name("far_ego")
    plants, drivers, states, _, _, co = _add_nvs(builder, scenario, far.get_output_port(0),
                                                 sumo, with_ego=False)
    logs = [_dense_logs(builder, plant, port, None, f"nv_{i + 1}")[0]
            for i, (plant, port) in enumerate(zip(plants, states))]
    for i, lg in enumerate(logs):
        lg.set_name(f"log_nv_{i + 1}")
    return builder.Build(), plants, logs, co, drivers
