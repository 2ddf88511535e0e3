"""Named views (Drake's ``namedview``) of the plants' states and the systems' vector states and
status outputs: each names every entry of what it views, and its fields read what the
systems computed."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aimpc_drake.diagram import build_closed_loop
from aimpc_drake.faults import OBS_KINDS
from aimpc_drake.models import EgoCommand, EgoState, NvState
from aimpc_drake.params import load_scenario
from aimpc_drake.systems import ego_controller, estimator, nv_controller
from aimpc_drake.systems._nv_driver import DriverStatus
from aimpc_drake.systems.ego_plant import EgoPlant
from aimpc_drake.systems.nv_idm import NvIdmDriver
from aimpc_drake.systems.nv_plant import NvPlant
from aimpc_drake.systems.nv_replay import ReplayMemory
from aimpc_drake.systems.observation_faults import (LastObservation, NvObservationFaults,
                                                    ObsFaults)

from tests.helpers import TEST_BACKEND, run_system

A = load_scenario("A")


def _out_size(system, name):
    return system.GetOutputPort(name).size()


def test_each_view_names_every_entry_of_its_vector():
    plant, nv_plant = EgoPlant(A.vehicle), NvPlant(A.vehicle)
    ctrl = ego_controller.AimpcController.from_scenario(A, backend=TEST_BACKEND)
    nvc = nv_controller.NvQcqpController.from_scenario(A)
    est = estimator.NvWeightEstimator.from_scenario(A)
    obs = NvObservationFaults.from_scenario(A)
    drv = NvIdmDriver.from_scenario(A)
    sizes = {
        EgoState: _out_size(plant, "state"), NvState: _out_size(nv_plant, "state"),
        EgoCommand: _out_size(ctrl, "command"),
        ego_controller.SolverStats: _out_size(ctrl, "solver_stats"),
        nv_controller.NvStatus: _out_size(nvc, "nv_status"),
        nvc.Plan: 2 + A.nv_mpc.T,
        estimator.NvWeights: _out_size(est, "alpha"),
        estimator.EstimatorStatus: _out_size(est, "estimator_status"),
        ObsFaults: _out_size(obs, "obs_faults"), LastObservation: 1 + 3,
        DriverStatus: _out_size(drv, "nv_status"), ReplayMemory: 2,
    }
    for view, size in sizes.items():
        assert len(view.get_fields()) == size, view
    assert EgoPlant.State is EgoState and NvPlant.State is NvState
    assert ObsFaults.get_fields() == OBS_KINDS


def test_plant_named_state_reads_the_context_and_survives_scalar_conversion():
    plant = EgoPlant(A.vehicle, [1.0, 2.0, 3.0, 0.5, 0.1])
    ctx = plant.CreateDefaultContext()
    x = plant.named_state(ctx)
    assert (x.s, x.v, x.a, x.l, x.r_l) == (1.0, 2.0, 3.0, 0.5, 0.1)
    plant.set_state(ctx, [4.0, 5.0, 6.0, 1.0, 0.0])
    assert plant.named_state(ctx).v == 5.0
    ad = plant.ToAutoDiffXd()
    assert ad.State is EgoState and ad.named_state(ad.CreateDefaultContext()).s.value() == 1.0


def test_named_fields_read_what_the_closed_loop_computed():
    loop = build_closed_loop(A, "aimpc", backend=TEST_BACKEND, time_limit_s=10.0)
    sim = Simulator(loop.diagram)
    ctx = sim.get_mutable_context()
    sim.AdvanceTo(2.0)
    rec = loop.step_records(ctx)[-1]
    stats = ego_controller.SolverStats(
        loop.ego_controller.GetOutputPort("solver_stats").Eval(
            loop.ego_controller.GetMyContextFromRoot(ctx)))
    assert ego_controller.STATUS_NAMES[int(stats.status_code)] == rec.status
    assert stats.solve_time_s == rec.solve_time_s and stats.nodes == rec.nodes
    nv_ctx = loop.nv_controllers[0].GetMyContextFromRoot(ctx)
    status = nv_controller.NvStatus(loop.nv_controllers[0].GetOutputPort("nv_status").Eval(nv_ctx))
    assert nv_controller.STATUS_NAMES[int(status.code)] == "optimal"
    # The plan's reference origin is the NV's start (first update at t = 0, s_ref0 = s1).
    plan = loop.nv_controllers[0].Plan(nv_ctx.get_discrete_state(2).get_value())
    assert plan.initialised == 1.0
    assert plan.s_ref0_m == pytest.approx(A.initial.ego_s0_m + A.nvs[0].offset_m)
    est_ctx = loop.estimators[0].GetMyContextFromRoot(ctx)
    est_status = estimator.EstimatorStatus(
        loop.estimators[0].GetOutputPort("estimator_status").Eval(est_ctx))
    assert est_status.samples == A.estimator.r + 1
    alpha = estimator.NvWeights(loop.estimators[0].GetOutputPort("alpha").Eval(est_ctx))
    assert alpha.alpha_s + alpha.alpha_v + alpha.alpha_a == pytest.approx(1.0)
    nv = loop.nv_plants[0].named_state(ctx)
    assert nv.s > A.initial.ego_s0_m + A.nvs[0].offset_m and nv.v > 0


def test_driver_status_view_names_the_rule_drivers_output():
    drv = NvIdmDriver.from_scenario(A)
    ctx = run_system(drv, {"nv_state": [0.0, 14.0, 0.0],
                           "ego_state": [10.0, 10.0, 0.0, 0.9, 0.0]})
    st = DriverStatus(drv.GetOutputPort("nv_status").Eval(ctx))
    assert st.code == 3 and st.reacting == 1.0 and st.compute_time_s >= 0.0
    assert np.array_equal(np.asarray(st), drv.GetOutputPort("nv_status").Eval(ctx))


def test_default_names_are_unique_so_a_composer_can_add_several():
    """Two plants, two drivers, two estimators and two step-record loggers built with their
    default names live in one builder (Drake refuses two systems of one name)."""
    from pydrake.systems.framework import DiagramBuilder

    from aimpc_drake.systems.ego_controller import AimpcController
    from aimpc_drake.systems.estimator import NvWeightEstimator
    from aimpc_drake.systems.nv_idm import NvIdmDriver
    from aimpc_drake.systems.record_logger import log_abstract_output

    b = DiagramBuilder()
    plants = [b.AddSystem(NvPlant(A.vehicle)) for _ in range(2)]
    b.AddSystem(EgoPlant(A.vehicle))
    b.AddSystem(EgoPlant(A.vehicle))
    for _ in range(2):
        b.AddSystem(NvIdmDriver(A.vehicle, A.road, A.nv_driver, 16.0))
        b.AddSystem(NvWeightEstimator(A.vehicle, A.dt_s, A.estimator, A.nv_mpc, 16.0, 1.0))
    ctrls = [b.AddSystem(AimpcController.from_scenario(A, method="cv", name=None))
             for _ in range(2)]
    for c in ctrls:
        log_abstract_output(c.GetOutputPort("step_record"), b, A.dt_s)
    names = [s.get_name() for s in b.Build().GetSystems()]
    assert len(names) == len(set(names))
    assert plants[0].get_name() != plants[1].get_name()
