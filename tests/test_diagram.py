"""The closed-loop diagram: one diagram, several contexts.  All per-step memory of every system
lives in its Context, so two contexts of one diagram advanced interleaved give exactly what each
gives when run alone."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aimpc_drake.diagram import build_closed_loop, initial_ego_state, initial_nv_states
from aimpc_drake.params import load_scenario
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
