"""The closed-loop diagram for K = 1..3 NVs: its systems, names and wiring, and one diagram run
from several contexts.  All per-step memory of every system lives in its Context, so two
contexts of one diagram advanced interleaved give exactly what each gives when run alone."""

import dataclasses
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aimpc_drake.diagram import build_closed_loop, initial_ego_state, initial_nv_states
from aimpc_drake.params import load_scenario, scenario_from_dict
from aimpc_drake.simulate import run_closed_loop
from tests.helpers import TEST_BACKEND

SC = load_scenario("A")
T_END = 4.0


def _new_sim(loop, nv_offset_m):
    """A simulator on its own context whose NV starts ``nv_offset_m`` ahead of the default."""
    sim = Simulator(loop.diagram, loop.diagram.CreateDefaultContext())
    ctx = sim.get_mutable_context()
    x = loop.nv_plants[0].get_state(ctx)
    x[0] += nv_offset_m
    loop.nv_plants[0].set_state(ctx, x)
    sim.Initialize()
    return sim


def _advance(sims, t_end):
    """Advance every simulator in turn, 0.3 s at a time (not a multiple of the control period:
    the switches fall mid-period).  The same schedule for a run alone gives the same steps
    (the exact plants have no integrator; the integrated ones the same step sizes), so equality
    is exact."""
    t = 0.0
    while t < t_end - 1e-9:
        t = min(t + 0.3, t_end)
        for sim in sims:
            sim.AdvanceTo(t)


def _trace(loop, sim):
    ctx = sim.get_context()
    return tuple(loop.loggers[name].FindLog(ctx).data().copy()
                 for name in ("ego", "nv_1", "command", "solver_stats"))


@pytest.mark.parametrize("method", ["aimpc", "nonadaptive"])
def test_two_contexts_interleaved_equal_separate_runs(method):
    loop = build_closed_loop(SC, method, TEST_BACKEND)
    offsets = (0.0, -6.0)
    alone = []
    for off in offsets:
        sim = _new_sim(loop, off)
        _advance([sim], T_END)
        alone.append(_trace(loop, sim))
    sims = [_new_sim(loop, off) for off in offsets]
    _advance(sims, T_END)
    for want, sim in zip(alone, sims):
        got = _trace(loop, sim)
        np.testing.assert_array_equal(got[0], want[0])  # ego states
        np.testing.assert_array_equal(got[1], want[1])  # NV states
        np.testing.assert_array_equal(got[2], want[2])  # ego commands
        rows = [0, 2, 3, 4]  # status, nodes, cost, backend per step (not the wall time)
        np.testing.assert_array_equal(got[3][rows], want[3][rows])
    # The two initial conditions really lead to different runs.
    assert not np.allclose(alone[0][0], alone[1][0])


def test_built_once_rerun_from_new_initial_states_equals_a_fresh_build():
    """``ClosedLoop.set_initial_states`` on a new context of one diagram gives the run a diagram
    built for those initial states gives (what a sweep needs)."""
    other = SC.replace(initial={"nv_offset_m": SC.nvs[0].offset_m - 6.0,
                                "ego_v0_m_s": SC.initial.ego_v0_m_s + 1.0})
    fresh = build_closed_loop(other, "nonadaptive", TEST_BACKEND)
    sim = Simulator(fresh.diagram)
    _advance([sim], T_END)
    want = _trace(fresh, sim)
    loop = build_closed_loop(SC, "nonadaptive", TEST_BACKEND)
    first = Simulator(loop.diagram)  # one run from the default states first
    _advance([first], T_END)
    sim = Simulator(loop.diagram, loop.diagram.CreateDefaultContext())
    loop.set_initial_states(sim.get_mutable_context(), initial_ego_state(other),
                            initial_nv_states(other))
    _advance([sim], T_END)
    got = _trace(loop, sim)
    for g, w in zip(got[:3], want[:3]):
        np.testing.assert_array_equal(g, w)


def test_step_records_are_logged_through_the_port_once_per_step():
    """The controller keeps only its current record; the diagram's step-record logger holds
    one record per control step (the last one read from the port at the end)."""
    loop = build_closed_loop(SC, "cv", TEST_BACKEND)
    sim = Simulator(loop.diagram)
    sim.AdvanceTo(2.0)
    recs = loop.step_records(sim.get_context())
    np.testing.assert_allclose([r.t for r in recs], 0.4 * np.arange(5), atol=1e-9)
    ctrl_ctx = loop.ego_controller.GetMyContextFromRoot(sim.get_context())
    assert loop.ego_controller.GetOutputPort("step_record").Eval(ctrl_ctx) == recs[-1]
    stats = loop.loggers["solver_stats"].FindLog(sim.get_context()).data()
    # solver_stats is logged at t_k before the update at t_k: column k+1 is step k.
    np.testing.assert_array_equal(stats[2, 1:5], [r.nodes for r in recs[:4]])


def test_exact_and_integrated_plants_give_the_same_closed_loop():
    """The exact plants (the default, no integrator) and the integrated ones (``sim.exact_plants
    = false``, at a tight integrator accuracy) give the same run: the same outcome and solver
    statuses, states within 1e-6."""
    runs = [run_closed_loop(SC.replace(sim={"exact_plants": exact,
                                            "integrator_accuracy": 1e-9}),
                            "aimpc", backend=TEST_BACKEND, hindrance=False)
            for exact in (True, False)]
    exact, integrated = runs
    assert exact.metrics.merge_time_s == integrated.metrics.merge_time_s
    assert exact.metrics.merge_position == integrated.metrics.merge_position
    assert [s.status for s in exact.steps] == [s.status for s in integrated.steps]
    np.testing.assert_allclose(exact.ego, integrated.ego, rtol=0, atol=1e-6)
    np.testing.assert_allclose(exact.nv, integrated.nv, rtol=0, atol=1e-6)
    # They are different computations (the integrated plant has an integration error).
    assert np.abs(exact.ego - integrated.ego).max() > 0


# ----------------------------------------------------------------------
# The closed-loop diagram grows with K: one plant, controller and estimator per NV, built by 
# build_closed_loop, unique names, stacked ports into the ego controller; K = 1 keeps the paper's 
# diagram.

def names(loop):
    return {s.get_name() for s in loop.diagram.GetSystems()}


def wiring(loop):
    """{(destination system, input port name): (source system, output port name)}."""
    out = {}
    for (dst, i), (src, o) in loop.diagram.connection_map().items():
        out[(dst.get_name(), dst.get_input_port(i).get_name())] = (
            src.get_name(), src.get_output_port(o).get_name())
    return out


@pytest.mark.parametrize("method", ["aimpc", "nonadaptive", "cv"])
def test_one_nv_is_the_same_diagram_with_one_nv(method):
    """K = 1 is K: the paper's loop has the names, muxes and ports of any K."""
    loop = build_closed_loop(load_scenario("A"), method, TEST_BACKEND)
    n = names(loop)
    assert {"nv_plant_1", "nv_controller_1", "nv_states_mux"} <= n
    assert not any(x in n for x in ("nv_plant", "nv_controller", "nv_plant_2"))
    assert ("nv_weight_estimator_1" in n) == (method == "aimpc")
    assert ("nv_alpha_mux" in n) == (method == "aimpc")
    assert loop.ego_controller.GetInputPort("nv_state").size() == 3
    assert len(loop.nv_plants) == len(loop.nv_controllers) == loop.n_nv == 1


@pytest.mark.parametrize("name, K", [("gap", 2), ("platoon", 3), ("two_lanes", 2)])
def test_knv_diagram_shape(name, K):
    sc = load_scenario(name)
    loop = build_closed_loop(sc, "aimpc", TEST_BACKEND)
    n = names(loop)
    for base in ("nv_plant", "nv_controller", "nv_weight_estimator"):
        assert {f"{base}_{i + 1}" for i in range(K)} <= n and base not in n
    assert {"nv_states_mux", "nv_alpha_mux"} <= n
    ctrl = loop.ego_controller
    assert ctrl.K == K and ctrl.GetInputPort("nv_state").size() == 3 * K
    assert ctrl.GetInputPort("alpha").size() == 3 * K
    assert ctrl.GetOutputPort("nv_plan").size() == 3 * K * (sc.ego_mpc.N + 1)
    w = wiring(loop)
    assert w[("ego_controller", "nv_state")] == ("nv_states_mux", "y0")
    assert w[("ego_controller", "alpha")] == ("nv_alpha_mux", "y0")
    for i in range(K):
        assert w[(f"nv_controller_{i + 1}", "nv_state")] == (f"nv_plant_{i + 1}", "state")
        assert w[(f"nv_plant_{i + 1}", "u")] == (f"nv_controller_{i + 1}", "u")
        assert w[(f"nv_weight_estimator_{i + 1}", "nv_state")] == (f"nv_plant_{i + 1}", "state")
        lead = sc.nv_leaders()[i]
        key = (f"nv_controller_{i + 1}", "leader_state")
        if lead >= 0:
            assert w[key] == (f"nv_plant_{lead + 1}", "state")
        else:
            assert not loop.nv_controllers[i].HasInputPort("leader_state")
    # Initial states: every NV where its spec puts it.
    ctx = loop.diagram.CreateDefaultContext()
    for plant, spec in zip(loop.nv_plants, sc.nvs):
        x = plant.GetOutputPort("state").Eval(plant.GetMyContextFromRoot(ctx))
        np.testing.assert_allclose(x, [spec.offset_m, spec.v0_m_s, 0.0])


def test_knv_fixed_weights_and_cv_have_no_estimators():
    sc = load_scenario("platoon")
    oracle = build_closed_loop(sc, "oracle", TEST_BACKEND)
    assert not any(x.startswith("nv_weight_estimator") for x in names(oracle))
    src = oracle.diagram.GetSubsystemByName("fixed_nv_weights")
    np.testing.assert_allclose(src.get_output_port(0).Eval(src.CreateDefaultContext()),
                               np.concatenate([n.q for n in sc.nvs]))
    cv = build_closed_loop(sc, "cv", TEST_BACKEND)
    assert "nv_alpha_mux" not in names(cv) and "fixed_nv_weights" not in names(cv)


def test_knv_every_driver_and_meshcat():
    sc = load_scenario("platoon")
    # Mixed traffic: a per-NV model, the default from nv_driver.model; followers get their
    # leader's state whatever their driver.
    mixed = sc.replace(nv_driver={"model": "idm"}, nvs=(
        sc.nvs[0], dataclasses.replace(sc.nvs[1], model="qcqp"),
        dataclasses.replace(sc.nvs[2], model="aggressive")))
    assert mixed.nv_models() == ("idm", "qcqp", "aggressive")
    loop = build_closed_loop(mixed, "cv", TEST_BACKEND)
    kinds = [type(d).__name__ for d in loop.nv_controllers]
    assert kinds == ["NvIdmDriver", "NvQcqpController", "NvAggressiveDriver"]
    assert not loop.nv_controllers[0].HasInputPort("leader_state")
    assert all(d.HasInputPort("leader_state") for d in loop.nv_controllers[1:])
    for bad, msg in (({"model": "krauss"}, "nvs[0].model = 'krauss' is out of range"),
                     ({"model": 3}, "nvs[0].model must be a name")):
        with pytest.raises(ValueError, match=re.escape(msg)) as exc:
            scenario_from_dict({"nvs": [{"offset_m": 0.0, **bad}]})
        assert "\n" not in str(exc.value)
    sc = load_scenario("gap")
    # Meshcat shows every NV (one box and one predicted path per NV).
    from pydrake.geometry import Meshcat
    mc = Meshcat()
    loop = build_closed_loop(sc, "cv", TEST_BACKEND, meshcat=mc)
    assert loop.meshcat_view.GetInputPort("nv_state").size() == 3 * sc.n_nv
    assert mc.HasPath("/cars/nv_1") and mc.HasPath("/cars/nv_2")
