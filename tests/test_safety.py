"""Safety by construction (issue 9): bad first observations, ramp end, continuous-time spacing,
no reversing; the independent safety checks on dense logs."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aimpc_drake.faults import FaultInjector
from aimpc_drake.metrics import min_speed_exact, safety_checks
from aimpc_drake.params import FaultParams, FaultSpec, load_scenario
from aimpc_drake.policy.references import first_reference
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.ego_controller import AimpcController

METHODS = ("aimpc", "nonadaptive", "cv", "ca")
SC_B = load_scenario("B")
STEPS_B = int(round(SC_B.sim.duration_s / SC_B.dt_s))


def _seed_only_at(kind: str, k: int, rate: float = 0.1) -> int:
    """A seed whose ``kind`` schedule fires at step k and at no other step of scenario B."""
    for seed in range(100000):
        inj = FaultInjector(FaultParams({kind: FaultSpec(rate, seed)}), SC_B.dt_s)
        if [j for j in range(STEPS_B) if inj.fires(kind, j)] == [k]:
            return seed
    raise AssertionError("no seed found")


# ------------------------------------------------------------------ bad first observations
def test_first_reference_never_from_a_bad_observation():
    assert first_reference(None, np.array([np.nan, 1, 0]), 0.0, 12.0) is None
    assert first_reference(None, None, 0.4, 12.0) is None
    assert first_reference(None, np.array([10.0, 1, 0]), 0.8, 12.0) == pytest.approx(10 - 9.6)
    assert first_reference(3.0, np.array([10.0, 1, 0]), 0.8, 12.0) == 3.0


@pytest.fixture(scope="module")
def fault_free_b():
    return {m: run_closed_loop(SC_B, m, backend="bnb", hindrance=False) for m in METHODS}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kind", ["obs_drop", "obs_hold"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_one_bad_observation_early_merges_like_fault_free(method, kind, k, fault_free_b):
    """One dropped (NaN) or held (stale) NV observation at step k = 0, 1 or 2 of scenario B:
    the run merges like the fault-free run (same side, merge time within 1 s), every later step
    is solved or uses the plan's prediction, and no step after the fault is a safe stop."""
    free = fault_free_b[method]
    sc = SC_B.replace(faults=FaultParams({kind: FaultSpec(0.1, _seed_only_at(kind, k))}))
    r = run_closed_loop(sc, method, backend="bnb", hindrance=False)
    assert kind in r.steps[k].faults
    later = [s.status for s in r.steps[k + 1:]]
    assert all(st in ("optimal", "predicted_nv", "time_limit_incumbent") for st in later), later
    assert r.metrics.merged == free.metrics.merged
    if free.metrics.merged:
        assert r.metrics.merge_position == free.metrics.merge_position
        # A gap restarts aiMPC's estimation window (r + 1 consecutive samples): its estimate,
        # and with it the merge, may come up to (r + 1) dt later.
        slack = (sc.estimator.r + 1) * sc.dt_s if method == "aimpc" else 0.5
        assert abs(r.metrics.merge_time_s - free.metrics.merge_time_s) <= slack + 1e-9
    assert not r.metrics.collision and not r.metrics.ran_off_ramp


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("k", [0, 1, 2])
def test_nan_observation_early_leaves_no_nan_state(method, k):
    """A NaN NV observation (no fault schedule: the controller cannot know it is coming) at step
    k: the controller's reference positions are finite afterwards and the next step solves."""
    sc = SC_B
    ctrl = AimpcController(sc, mode="cv" if method == "cv" else "ca" if method == "ca"
                           else "joint", backend="bnb")
    ctx = ctrl.CreateDefaultContext()
    x_ego = np.array([0.0, sc.initial.ego_v0_m_s, 0.0, 0.0, 0.0])
    nv_v = sc.initial.nv_v0_m_s
    sim = Simulator(ctrl, ctx)
    if method == "aimpc":
        ctrl.GetInputPort("alpha").FixValue(ctx, np.array([0.0, 1.0, 0.0]))
    dt = sc.dt_s
    for j in range(k + 2):
        t = j * dt
        x_e = x_ego + np.array([x_ego[1] * t, 0, 0, 0, 0])
        x_n = (np.full(3, np.nan) if j == k
               else np.array([sc.initial.nv_offset_m + nv_v * t, nv_v, 0.0]))
        ctrl.GetInputPort("ego_state").FixValue(ctx, x_e)
        ctrl.GetInputPort("nv_state").FixValue(ctx, x_n)
        sim.AdvanceTo(t + 1e-6)  # the update at t_j reads these inputs
    assert len(ctx.get_abstract_state(0).get_value().history) == k + 2
    st = ctx.get_abstract_state(0).get_value()
    assert st.nv_s_ref0 is not None and math.isfinite(st.nv_s_ref0)
    assert math.isfinite(st.ego_s_ref0)
    assert st.history[-1].status in ("optimal", "time_limit_incumbent"), st.history[-1]
    assert math.isfinite(st.history[-1].cost)
