"""LeafSystem structure: ports, sizes, direct feedthrough; the controller's update and fallback."""

import numpy as np
import pytest

from aimpc_drake.diagram import build_closed_loop
from aimpc_drake.params import load_scenario
from aimpc_drake.policy import fallback
from aimpc_drake.systems.ego_controller import STATUS_CODES, AimpcController

from tests.helpers import TEST_BACKEND, run_system

SC = load_scenario("A")
N = SC.ego_mpc.N


@pytest.mark.parametrize("method, alpha_port", [("aimpc", True), ("nonadaptive", False),
                                                 ("cv", False)])
def test_controller_ports_and_feedthrough(method, alpha_port):
    """Only aiMPC has an ``alpha`` port (its weights come from the estimators); a fixed-weight
    method takes them as a parameter, cv / ca use none."""
    c = AimpcController.from_scenario(SC, method=method)
    ins = {c.get_input_port(i).get_name(): c.get_input_port(i).size()
           for i in range(c.num_input_ports())}
    assert ins == {"ego_state": 5, "nv_state": 3, "obs_faults": 3, "nv_identity": 1,
                   **({"alpha": 3} if alpha_port else {})}
    outs = {c.get_output_port(i).get_name() for i in range(c.num_output_ports())}
    assert outs == {"command", "ego_plan", "nv_plan", "solver_stats", "step_record"}
    assert c.GetOutputPort("command").size() == 2
    assert c.GetOutputPort("ego_plan").size() == (N + 1) * 5
    assert c.GetOutputPort("nv_plan").size() == (N + 1) * 3
    # Outputs come from state only: no algebraic loop, one solve per period.
    for i in range(c.num_input_ports()):
        for o in range(c.num_output_ports()):
            assert not c.HasDirectFeedthrough(i, o)


@pytest.mark.parametrize("method, model, weights", [
    ("aimpc", "joint", None), ("nonadaptive", "joint", [1 / 3] * 3),
    ("oracle", "joint", list(SC.nvs[0].q)), ("fixed:1,0,0", "joint", [1, 0, 0]),
    ("fixed:0,2,2", "joint", [0, 0.5, 0.5]), ("cv", "cv", None), ("ca", "ca", None)])
def test_controller_takes_the_cli_method_names(method, model, weights):
    """One vocabulary: the controller takes the method names of `aimpc run --method`; the
    formulation's NV model and a fixed-weight method's weights follow from it."""
    c = AimpcController.from_scenario(SC, method=method)
    assert (c.method, c.mode, c.miqp.mode) == (method, model, model)
    if weights is None:
        assert c.nv_weights is None
    else:
        np.testing.assert_allclose(c.nv_weights, [weights], atol=1e-12)
    # The extrapolating models have no NV decision variables; the joint one has N of them.
    assert (c.miqp.uns is None) == (model != "joint")


def test_controller_method_errors_are_one_line():
    with pytest.raises(ValueError, match="method 'bogus'") as e:
        AimpcController.from_scenario(SC, method="bogus")
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="contradict"):
        AimpcController.from_scenario(SC, method="fixed:1,0,0", nv_weights=[[0, 1, 0]])
    with pytest.raises(ValueError, match="needs nv_weights"):
        AimpcController(SC.vehicle, SC.road, SC.ego_mpc, 16.0, method="oracle")
    idm = SC.replace(nv_driver={"model": "idm"})
    with pytest.raises(ValueError, match="'oracle'.*has none"):
        AimpcController.from_scenario(idm, method="oracle")


def test_fixed_method_uses_its_weights_in_a_composed_diagram():
    """A composer's controller with ``fixed:0,1,0`` and nothing on any weight port solves the
    MIQP with (0, 1, 0), not equal weights."""
    c = AimpcController.from_scenario(SC, method="fixed:0,1,0", backend="bnb")
    ctx = _step(c, [0, 10, 0, 0, 0], [0, 12, 0])
    rec = c.GetOutputPort("step_record").Eval(ctx)
    np.testing.assert_allclose(rec.miqp_update.alpha, [[0.0, 1.0, 0.0]])


def test_aimpc_without_an_estimator_refuses_to_run():
    c = AimpcController.from_scenario(SC, method="aimpc", backend="bnb")
    with pytest.raises(RuntimeError, match="'alpha' port, which is not connected"):
        _step(c, [0, 10, 0, 0, 0], [0, 12, 0])


def _step(controller, x_ego, x_nv, t_end=0.0):
    return run_system(controller, {"ego_state": x_ego, "nv_state": x_nv}, t_end)


def test_controller_update_solves_once_and_holds():
    c = AimpcController.from_scenario(SC, method="cv", backend="auto", time_limit_s=30)
    ctx = _step(c, [0, 10, 0, 0, 0], [0, 12, 0])
    cmd = c.GetOutputPort("command").Eval(ctx)
    stats = c.GetOutputPort("solver_stats").Eval(ctx)
    assert stats[0] == STATUS_CODES["optimal"]
    assert SC.vehicle.u_min_m_s2 - 1e-6 <= cmd[0] <= SC.vehicle.u_max(10.0) + 1e-6
    assert cmd[1] in (0.0, 1.0)
    plan = c.GetOutputPort("ego_plan").Eval(ctx).reshape(N + 1, 5)
    np.testing.assert_allclose(plan[0], [0, 10, 0, 0, 0], atol=1e-6)
    rec = c.GetOutputPort("step_record").Eval(ctx)
    assert rec.t == 0.0 and rec.status == "optimal" and rec.solve_time_s > 0
    # Evaluating outputs again does not solve again (a new solve has another wall time).
    c.GetOutputPort("command").Eval(ctx)
    assert c.GetOutputPort("step_record").Eval(ctx) == rec


def test_controller_nan_input_is_reported_and_safe():
    c = AimpcController.from_scenario(SC, method="cv")
    ctx = _step(c, [0, np.nan, 0, 0, 0], [0, 12, 0])
    rec = c.GetOutputPort("step_record").Eval(ctx)
    assert rec.status == "bad_input"
    cmd = c.GetOutputPort("command").Eval(ctx)
    assert np.all(np.isfinite(cmd)) and cmd[1] == 0.0


def test_controller_infeasible_falls_back_to_braking_in_lane():
    c = AimpcController.from_scenario(SC, method="cv")
    # Ego in the NV's lane, overlapping it: infeasible; no previous plan -> safe stop.
    ctx = _step(c, [0, 12, 0, 1.0, 0], [0.5, 12, 0])
    rec = c.GetOutputPort("step_record").Eval(ctx)
    assert rec.status == "fallback_safe_stop"
    assert rec.solver_status == "infeasible"
    cmd = c.GetOutputPort("command").Eval(ctx)
    assert cmd[0] == SC.vehicle.u_min_m_s2 and cmd[1] == 1.0


@pytest.mark.parametrize("method", ["aimpc", "nonadaptive", "cv", "ca"])
def test_diagram_is_named_and_wired(method):
    loop = build_closed_loop(SC, method)
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert {"ego_plant", "nv_plant_1", "ego_controller", "nv_controller_1"} <= names
    assert ("nv_weight_estimator_1" in names) == (method == "aimpc")
    assert ("fixed_nv_weights" in names) == (method == "nonadaptive")
    dot = loop.diagram.GetGraphvizString(max_depth=1)
    assert "ego_controller" in dot and "nv_controller_1" in dot


def test_safe_action_depends_on_where_the_ego_is():
    c = AimpcController.from_scenario(SC, method="cv")
    veh = SC.vehicle
    nv = np.array([20.0, 12.0, 0.0])
    # In the NV's lane, ahead of it: accelerate away (braking would close the gap).
    u, lane = c._safe_command(np.array([30.0, 12.0, 0.0, 0.8, 0.0]), nv)
    assert u == pytest.approx(veh.u_max(12.0)) and lane == 1.0
    # In the NV's lane, behind it: brake hard.
    u, lane = c._safe_command(np.array([10.0, 12.0, 0.0, 0.8, 0.0]), nv)
    assert u == veh.u_min_m_s2 and lane == 1.0
    # NV unknown while in its lane: brake hard.
    u, _ = c._safe_command(np.array([30.0, 12.0, 0.0, 0.8, 0.0]), np.full(3, np.nan))
    assert u == veh.u_min_m_s2
    # Acceleration-lane side, far from the ramp end: gentle braking only, back to lane 0.
    u, lane = c._safe_command(np.array([10.0, 12.0, 0.0, 0.2, 0.0]), nv)
    assert -1.5 < u < 0.0 and lane == 0.0
    # Same place, but moving left: its body will enter the NV's lane before the return command
    # acts.  Behind a slower NV (gap closing) it brakes hard; ahead of a faster NV it speeds away.
    assert fallback.lateral_peak(SC.vehicle, 0.22, 0.4, 0.0) > c.miqp.l_in > 0.22
    slow, fast = np.array([20.0, 10.0, 0.0]), np.array([20.0, 14.0, 0.0])
    u, lane = c._safe_command(np.array([10.0, 12.0, 0.0, 0.22, 0.4]), slow)
    assert u == veh.u_min_m_s2 and lane == 0.0
    u, lane = c._safe_command(np.array([30.0, 12.0, 0.0, 0.22, 0.4]), fast)
    assert u == pytest.approx(veh.u_max(12.0)) and lane == 0.0
    u, _ = c._safe_command(np.array([10.0, 12.0, 0.0, 0.22, 0.4]), np.full(3, np.nan))
    assert u == veh.u_min_m_s2
    # ... but behind an NV pulling away (study A, t = 2.0 s) the gentle stop is enough.
    u, _ = c._safe_command(np.array([10.0, 12.0, 0.0, 0.22, 0.4]), fast)
    assert -1.5 < u < 0.0
    # Moving right, away from the NV's lane: the gentle stop.
    u, _ = c._safe_command(np.array([10.0, 12.0, 0.0, 0.2, -0.3]), slow)
    assert -1.5 < u < 0.0


def test_observation_faults_reach_the_controller_only_through_its_port():
    """An obs_hold flag on ``obs_faults`` makes the NV observation stale (recorded); the same
    scenario faults with the port unconnected change nothing."""
    from aimpc_drake.params import FaultParams, FaultSpec

    faulty = SC.replace(faults=FaultParams({"obs_hold": FaultSpec(1.0)}))
    x_ego, x_nv = [0, 10, 0, 0, 0], [-20, 12, 0]
    c = AimpcController.from_scenario(faulty, method="cv")
    rec = c.GetOutputPort("step_record").Eval(run_system(
        c, {"ego_state": x_ego, "nv_state": x_nv}))
    assert rec.faults == () and rec.status == "optimal"
    c = AimpcController.from_scenario(faulty, method="cv")
    rec = c.GetOutputPort("step_record").Eval(run_system(
        c, {"ego_state": x_ego, "nv_state": x_nv, "obs_faults": [0, 0, 1]}))
    assert rec.faults == ("obs_hold",) and "stale NV observation" in rec.detail
    assert rec.status == "bad_input"  # no plan yet to predict the NV from: safe stop


def test_another_car_in_a_slot_refixes_its_reference():
    """``nv_identity`` (SUMO traffic's slots): when the slot's car changes, its reference
    position is re-fixed by the new car's observation (s - v_ref t), else kept."""
    from pydrake.systems.analysis import Simulator

    c = AimpcController.from_scenario(SC, method="cv", backend=TEST_BACKEND)
    sim = Simulator(c)
    ctx = sim.get_mutable_context()
    c.GetInputPort("ego_state").FixValue(ctx, [0.0, 10.0, 0.0, 0.0, 0.0])
    c.GetInputPort("nv_state").FixValue(ctx, [20.0, 16.0, 0.0])
    c.GetInputPort("nv_identity").FixValue(ctx, [5.0])
    sim.Initialize()
    sim.AdvanceTo(0.0)
    ref = lambda: ctx.get_abstract_state(0).get_value().nv_s_ref0[0]  # noqa: E731
    assert ref() == pytest.approx(20.0)
    dt, v_ref = SC.dt_s, SC.nvs[0].v_ref
    # (the update at t_k runs when the Simulator leaves t_k: in the next AdvanceTo)
    c.GetInputPort("nv_state").FixValue(ctx, [40.0, 16.0, 0.0])
    sim.AdvanceTo(2 * dt)                   # the update at dt, the same car: kept
    assert ref() == pytest.approx(20.0)
    c.GetInputPort("nv_state").FixValue(ctx, [60.0, 16.0, 0.0])
    c.GetInputPort("nv_identity").FixValue(ctx, [6.0])
    sim.AdvanceTo(3 * dt)                   # the update at 2 dt, another car: re-fixed by it
    assert ref() == pytest.approx(60.0 - v_ref * 2 * dt)
