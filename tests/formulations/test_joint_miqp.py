"""The joint MIQP's constraints on hand-built cases (no solver needed) and on solved plans."""


import numpy as np
import pytest

from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import load_scenario
from aimpc_drake.road import lane_thresholds
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from tests.helpers import update1

SC = load_scenario("A")
D_SAFE = SC.vehicle.length_m + SC.ego_mpc.gap_m


@pytest.fixture(scope="module")
def miqp():
    m = JointMiqp.from_scenario(SC, "joint")
    # NV 10 m behind: "ahead" is reachable from the first predicted step on.
    upd = update1(m, 0.0, [0, 10, 0, 0, 0], [-10, 12, 0], 0, np.full(3, 1 / 3))
    m.test_update = upd  # the update's derived data (the spacing used)
    return m


def collision_rows_ok(m, k, ds, beta, mu):
    """Evaluate paper eq. (3) at step k (0-based predicted step) for s_e - s_n = ds."""
    N = m.N
    ev = m.collision.evaluator()
    A, lb = ev.GetDenseA(), ev.lower_bound()
    z = np.zeros(4 * N)
    z[k], z[N + k] = ds, 0.0
    z[2 * N + k], z[3 * N + k] = beta, mu
    rows = A @ z
    return rows[k] >= lb[k] - 1e-9 and rows[N + k] >= lb[N + k] - 1e-9


@pytest.mark.parametrize("k", [0, 7, 14])
def test_big_m_semantics(miqp, k):
    eps = 0.1
    # The sampled spacing is L + gap raised by what the bodies can close between samples
    # (max|a_e - a_n| dt^2 / 8), so the gap holds in continuous time.
    D_SAFE = miqp.test_update.d[0, k]  # (target-lane NV, step)
    veh, dt = SC.vehicle, SC.dt_s
    dip = (max(veh.b1_m_s2, veh.b2_m_s2) - veh.u_min_m_s2) * dt**2 / 8
    assert D_SAFE == pytest.approx(SC.vehicle.length_m + SC.ego_mpc.gap_m + dip)
    # Ahead (beta = 1, mu = 1): binds s_e - s_n >= L + gap.
    assert collision_rows_ok(miqp, k, D_SAFE + eps, 1, 1)
    assert not collision_rows_ok(miqp, k, D_SAFE - eps, 1, 1)
    assert not collision_rows_ok(miqp, k, -D_SAFE - eps, 1, 1)
    # Behind (beta = 0, mu = 1): binds s_n - s_e >= L + gap.
    assert collision_rows_ok(miqp, k, -D_SAFE - eps, 0, 1)
    assert not collision_rows_ok(miqp, k, -D_SAFE + eps, 0, 1)
    assert not collision_rows_ok(miqp, k, D_SAFE + eps, 0, 1)
    # Other lane (mu = 0): both relaxed for any gap the horizon can produce.
    reach = miqp.M_collision[0, k] - D_SAFE
    assert reach > D_SAFE + eps  # the cases above lie inside the reachable set
    for ds in np.linspace(-reach, reach, 13):
        assert collision_rows_ok(miqp, k, ds, 0, 0)
        assert collision_rows_ok(miqp, k, ds, 1, 0)
    # Overlap in the same lane is infeasible whichever side is chosen.
    for beta in (0, 1):
        assert not collision_rows_ok(miqp, k, 0.0, beta, 1)


def test_big_m_exceeds_reachable_gap_error(miqp):
    """M_k must exceed (L + gap) + |s_e - s_n| for every admissible input sequence."""
    rng = np.random.default_rng(0)
    d = DiscreteModels.build(SC.vehicle, SC.dt_s)
    veh = SC.vehicle
    for _ in range(200):
        xe, xn = np.array([0, 10, 0.0]), np.array([-10, 12, 0.0])
        worst = np.zeros(miqp.N)
        for k in range(miqp.N):
            for x in (xe, xn):
                u = rng.uniform(veh.u_min_m_s2, veh.u_max(x[1]))
                if x[1] < 0.5:
                    u = max(u, 0.0)
                x[:] = d.Ad_nv @ x + d.Bd_nv[:, 0] * u
            worst[k] = abs(xe[0] - xn[0])
        assert np.all(D_SAFE + worst < miqp.M_collision[0])


def test_lane_thresholds_keep_bodies_apart():
    l_in, l_clear = lane_thresholds(SC.vehicle, SC.road)
    W, w = SC.road.lane_width_m, SC.vehicle.width_m
    # mu = 0 (l <= l_in): ego's body stays below the line between the lanes (0.5).
    assert (l_in * W + w / 2) == pytest.approx(0.5 * W)
    # rho = 1 (l >= l_clear): ego's body is fully above the line.
    assert (l_clear * W - w / 2) == pytest.approx(0.5 * W)


def test_lane_link_and_ramp_rows(miqp):
    N = miqp.N
    ev = miqp.lane_link.evaluator()
    A, ub = ev.GetDenseA(), ev.upper_bound()
    for l, mu, ok in [(0.2, 0, True), (0.3, 0, False), (0.3, 1, True), (0.45, 1, True)]:
        z = np.zeros(2 * N)
        z[3], z[N + 3] = l, mu
        assert ((A @ z)[3] <= ub[3] + 1e-9) == ok, (l, mu)


def test_rejects_nonfinite_state(miqp):
    with pytest.raises(ValueError, match="non-finite"):
        update1(miqp, 0.0, [0, np.nan, 0, 0, 0], [0, 12, 0], 0)
    with pytest.raises(ValueError):
        JointMiqp.from_scenario(SC, "bogus")


@pytest.mark.parametrize("mode", ["cv", "ca"])
def test_extrapolation(mode):
    m = JointMiqp.from_scenario(SC, mode)
    pred = m.extrapolate(np.array([5.0, 10.0, -1.0]), mode)
    t = SC.dt_s * np.arange(1, m.N + 1)
    if mode == "cv":
        np.testing.assert_allclose(pred[:, 0], 5 + 10 * t)
        np.testing.assert_allclose(pred[:, 1], 10)
    else:
        v = np.maximum(10 - t, 0)
        np.testing.assert_allclose(pred[:, 1], v, atol=1e-12)
        # Until it stops: s = s0 + v0 t + a t^2 / 2.
        stop = t <= 10
        np.testing.assert_allclose(pred[stop, 0], 5 + 10 * t[stop] - 0.5 * t[stop] ** 2)
        assert np.all(np.diff(pred[:, 0]) >= -1e-12)


def test_lateral_reach_enumerates_single_switch_sequences(miqp):
    reach = miqp.lateral_reach(np.zeros(2), 0)
    assert reach.shape == (miqp.N + 1, miqp.N)
    assert np.allclose(reach[-1], 0.0)          # never switch: stays in lane 0
    assert np.all(np.diff(reach[0]) > 0)        # switch now: monotone towards lane 1
    assert reach[0, -1] == pytest.approx(1.0, abs=0.02)


# ---------------------------------------------------------------- solved plans
@pytest.fixture(scope="module")
def solved():
    m = JointMiqp.from_scenario(SC, "joint")
    upd = update1(m, 0.0, [0, 10, 0, 0, 0], [0, 12, 0], 0, np.full(3, 1 / 3))
    res = solve(m.prog, backend="auto", structured=StructuredMergeBnb(m).bound(upd),
                branch_priority=m.branch_priority(), time_limit_s=60)
    assert res.is_success(), res.detail
    return m, res, m.unpack(res.get_x_val(), 0.0)


def test_plan_respects_model(solved):
    m, res, plan = solved
    veh = SC.vehicle
    d = m.models
    for k in range(m.N):
        np.testing.assert_allclose(plan.ego_states[k + 1],
                                   d.Ad @ plan.ego_states[k] + d.Bd @ plan.ego_inputs[k],
                                   atol=1e-5)
        ua, v = plan.ego_inputs[k, 0], plan.ego_states[k, 1]
        assert veh.u_min_m_s2 - 1e-5 <= ua <= veh.u_max(v) + 1e-5
    # Lane command: binary, at most one change (no chattering), no straddling plan.
    ul = plan.ego_inputs[:, 1]
    assert set(np.unique(ul)) <= {0.0, 1.0}
    assert np.count_nonzero(np.diff(ul)) <= 1
    # Wherever the ego's body is in the NV's lane, the gap constraint holds.
    l_in, _ = lane_thresholds(SC.vehicle, SC.road)
    ds = plan.ego_states[1:, 0] - plan.nv_states[0, 1:, 0]
    in_lane = plan.ego_states[1:, 3] > l_in + 1e-6
    assert np.all(np.abs(ds[in_lane]) >= D_SAFE - 1e-4)


def test_infeasible_overlap_is_reported_not_raised():
    m = JointMiqp.from_scenario(SC, "cv")
    # Ego already in the NV's lane, right beside it, same speed: no plan can separate them.
    upd = update1(m, 0.0, [0, 12, 0, 1.0, 0], [0.5, 12, 0], 1)
    res = solve(m.prog, backend="auto", structured=StructuredMergeBnb(m).bound(upd),
                time_limit_s=30)
    assert not res.is_success()
    assert res.status == "infeasible"
