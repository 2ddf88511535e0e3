"""The joint MIQP for K = 1..6 NVs: its constraints on hand-built cases (no solver needed) and on
solved plans; K = 1 gives the paper's program's recorded plans."""


import json

import numpy as np
import pytest

from aimpc_drake.formulations.joint_miqp import MAX_NVS, NV_U_REG, JointMiqp
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import load_scenario
from aimpc_drake.road import lane_thresholds
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from tests.helpers import REPO_ROOT, update1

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


@pytest.mark.parametrize("lat0, ul", [((0.0, 0.0), 0), ((0.37, 0.8), 1), ((1.0, 0.0), 1),
                                       ((0.6, -0.4), 0)])
def test_lateral_rollouts_equal_the_step_by_step_recursion(miqp, lat0, ul):
    """The vectorised roll-outs are the recursion x+ = Ad x + Bd u per sequence (to round-off),
    and a repeated call for the same state returns the same values."""
    N, Ad, Bd = miqp.N, miqp.models.Ad[3:, 3:], miqp.models.Bd[3:, 1]
    reach = np.empty((N + 1, N))
    fine = np.empty((N + 1, N, miqp.lat_maps.shape[0]))
    for j in range(N + 1):
        x = np.array(lat0, float)
        for k in range(N):
            u = 1 - ul if k >= j else ul
            fine[j, k] = miqp.lat_maps @ np.array([x[0], x[1], u])
            x = Ad @ x + Bd * u
            reach[j, k] = x[0]
    assert np.allclose(miqp.lateral_reach(np.array(lat0), ul), reach, rtol=0, atol=1e-13)
    assert np.allclose(miqp.lateral_fine(np.array(lat0), ul), fine, rtol=0, atol=1e-13)
    assert np.array_equal(miqp.lateral_fine(np.array(lat0), ul),
                          miqp.lateral_fine(np.array(lat0), ul))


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


# ----------------------------------------------------------------------
# The joint MIQP with K NVs: at K = 1 it is today's program; its K-NV rows mean what they say.

REFERENCE = REPO_ROOT / "tests" / "formulations" / "data" / "k1_reference_ea97dad.json"


def _k_form(inputs):
    """The single-NV update arguments in the K-NV shapes (K = 1)."""
    out = dict(inputs)
    out["x_nv"] = np.asarray(inputs["x_nv"], float)[None]
    if inputs.get("alpha") is not None:
        out["alpha"] = np.asarray(inputs["alpha"], float)[None]
    out["nv_s_ref0"] = [inputs["nv_s_ref0"]]
    return out


def _reference_cases():
    return json.loads(REFERENCE.read_text())


@pytest.mark.parametrize("case", range(0, 35, 3))
def test_k1_gives_the_paper_program_plans_of_the_reference(case):
    """Plans of the paper's one-NV program recorded in the reference file (closed-loop states
    of A, B, C; joint, CV and CA; tests/formulations/data/make_k1_reference.py): the program
    with K = 1 gives them again, to 1e-9 in cost and 1e-7 in the point."""
    r = _reference_cases()[case]
    sc = load_scenario(r["scenario"])
    inputs = {k: (np.array(v) if isinstance(v, list) else v) for k, v in r["inputs"].items()}
    m = JointMiqp.from_scenario(sc, r["mode"])
    assert m.K == 1
    u = m.update(**_k_form(inputs))
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(u))
    assert res.status == r["status"] == "optimal"
    assert res.get_optimal_cost() == pytest.approx(r["cost"], rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(res.get_x_val(), r["x"], rtol=0, atol=1e-7)
    plan = m.unpack(r["x"], 0.0)
    assert plan.nv_states.shape == (1, sc.ego_mpc.N + 1, 3)
    assert plan.beta.shape == (1, sc.ego_mpc.N)
    assert np.shape(u.inputs()["x_nv"]) == (1, 3) and u.x_nv.shape == (1, 3)


@pytest.mark.parametrize("kwargs,match", [
    (dict(nv_v_ref=[16.0] * (MAX_NVS + 1)), "nv_v_ref"),
    (dict(nv_v_ref=[]), "nv_v_ref"),
    (dict(nv_v_ref=[16.0, np.nan]), "nv_v_ref"),
    (dict(nv_v_ref=[16.0, 16.0], nv_lanes=(1, 3)), "nv_lanes"),
    (dict(nv_v_ref=[16.0, 16.0], nv_lanes=(1,)), "nv_lanes"),
    (dict(nv_v_ref=16.0, nv_lanes=(3,)), "nv_lanes"),
    (dict(nv_v_ref=[16.0, 16.0], nv_lanes=(1, 2), nv_leaders=(-1, 0)), "nv_leaders"),
    (dict(nv_v_ref=[16.0, 16.0], nv_leaders=(1, 0)), "nv_leaders"),
    (dict(nv_v_ref=[16.0] * 3, nv_leaders=(-1, 0, 0)), "nv_leaders"),
    (dict(nv_v_ref=[16.0] * 2, nv_follow_gap_m=-1.0), "nv_follow_gap_m"),
])
def test_bad_k_nv_arguments_are_one_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        JointMiqp(SC.vehicle, SC.road, SC.ego_mpc, kwargs.pop("nv_v_ref"), **kwargs)


def test_bad_update_shapes_are_one_clear_error():
    m = JointMiqp(SC.vehicle, SC.road, SC.ego_mpc, [16.0, 16.0])
    x_ego = [0, 12, 0, 0, 0]
    with pytest.raises(ValueError, match="x_nv shape"):
        m.update(0.0, x_ego, [10, 12, 0], 0)
    with pytest.raises(ValueError, match="alpha shape"):
        m.update(0.0, x_ego, [[10, 12, 0], [0, 12, 0]], 0, alpha=[1 / 3] * 3)
    with pytest.raises(ValueError, match="nv_s_ref0"):
        m.update(0.0, x_ego, [[10, 12, 0], [0, 12, 0]], 0, nv_s_ref0=[0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="non-finite"):
        m.update(0.0, x_ego, [[10, 12, 0], [np.nan, 12, 0]], 0)
    one = JointMiqp(SC.vehicle, SC.road, SC.ego_mpc, 16.0)   # a float: K = 1
    with pytest.raises(ValueError, match="x_nv shape"):
        one.update(0.0, x_ego, [10, 12, 0], 0)    # per-NV arrays, also for one NV


def test_default_leaders_follow_the_listed_order_per_lane():
    m = JointMiqp(SC.vehicle, SC.road, SC.ego_mpc, [16.0] * 5, nv_lanes=(1, 2, 1, 1, 2))
    assert m.nv_leaders == (-1, -1, 0, 2, 1)
    assert m.nv_pairs == ((0, 2), (2, 3), (1, 4))
    assert m.in_lane == (0, 2, 3) and m.K1 == 3


def _solve(m, upd, N_ok=True):
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    return res


@pytest.fixture(scope="module")
def two_nv():
    """A leader and a follower in the target lane, N = 6, the follower 2 m/s faster."""
    sc = SC.replace(ego_mpc={"N": 6})
    return JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0, 20.0])


def test_follower_keeps_its_gap_behind_the_leader_in_the_prediction(two_nv):
    m = two_nv
    x_nv = np.array([[60.0, 14.0, 0.0], [60.0 - m.d_nv - 1.0, 16.0, 0.0]])
    upd = m.update(0.0, [0, 14, 0, 0, 0], x_nv, 0, np.full((2, 3), 1 / 3), 0.0, x_nv[:, 0])
    np.testing.assert_allclose(upd.nv_spacing, m.d_nv)  # reachable: the full gap is asked
    res = _solve(m, upd)
    assert res.status == "optimal"
    xn = m.unpack(res.get_x_val(), 0.0).nv_states
    gap = xn[0, 1:, 0] - xn[1, 1:, 0]
    assert np.all(gap >= m.d_nv - 1e-6)
    # Without the row the faster follower would close in: the row is active.
    assert np.min(gap) == pytest.approx(m.d_nv, abs=1e-4)


def test_nvs_closer_than_the_gap_ask_only_what_an_admissible_trajectory_keeps(two_nv):
    m = two_nv
    x_nv = np.array([[60.0, 12.0, 0.0], [60.0 - m.vehicle.length_m - 0.5, 15.0, 0.0]])
    upd = m.update(0.0, [0, 14, 0, 0, 0], x_nv, 0, None, 0.0, x_nv[:, 0])
    assert np.all(upd.nv_spacing <= m.d_nv) and upd.nv_spacing[0, 0] < m.d_nv
    wit = m.nv_witness(x_nv)
    np.testing.assert_allclose(upd.nv_spacing[0], np.minimum(m.d_nv, wit[0] - wit[1] - 1e-3))
    res = _solve(m, upd)
    assert res.is_success()


def test_cost_is_the_ego_cost_plus_each_nvs_cost_with_its_own_weights(two_nv):
    m = two_nv
    N = m.N
    x_nv = np.array([[45.0, 14.0, 0.3], [20.0, 15.0, -0.2]])
    st = dict(t0=1.2, x_ego=np.array([10.0, 13.0, 0.5, 0.0, 0.0]), x_nv=x_nv, ul_applied=0,
              alpha=np.array([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]]), ego_s_ref0=-5.0,
              nv_s_ref0=x_nv[:, 0] - 1.2 * m.nv_v_refs + 1.0)
    upd = m.update(**st)
    res = _solve(m, upd)
    assert res.is_success()
    x = res.get_x_val()
    plan = m.unpack(x, st["t0"])
    tk = st["t0"] + m.dt * np.arange(1, N + 1)
    nv_total = 0.0
    for i in range(2):
        s_ref = st["nv_s_ref0"][i] + m.nv_v_refs[i] * tk
        xs = plan.nv_states[i, 1:]
        a = st["alpha"][i]
        nv_total += (a[0] * np.sum((xs[:, 0] - s_ref) ** 2)
                     + a[1] * np.sum((xs[:, 1] - m.nv_v_refs[i]) ** 2)
                     + a[2] * np.sum(xs[:, 2] ** 2) + NV_U_REG * np.sum(plan.nv_inputs[i] ** 2))
    ego = float(np.sum(m.prog.EvalBinding(m.ego_cost, x))
                + np.sum(m.prog.EvalBinding(m.lane_change_cost, x)))
    assert res.get_optimal_cost() == pytest.approx(ego + nv_total, rel=1e-9)


@pytest.mark.parametrize("mode", ["cv", "ca"])
def test_baselines_extrapolate_each_nv(mode):
    sc = SC.replace(ego_mpc={"N": 6})
    m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0] * 3, mode, nv_lanes=(1, 1, 2))
    x_nv = np.array([[70.0, 14.0, 0.5], [50.0, 13.0, -0.5], [20.0, 15.0, 0.2]])
    upd = m.update(0.0, [0, 14, 0, 0, 0], x_nv, 0)
    res = _solve(m, upd)
    assert res.is_success()
    xn = m.unpack(res.get_x_val(), 0.0).nv_states
    for i in range(3):
        np.testing.assert_allclose(xn[i, 1:], m.extrapolate(x_nv[i], mode), atol=1e-9)
        np.testing.assert_allclose(upd.nv_pred[i], m.extrapolate(x_nv[i], mode))
    assert not m.nv_spacings  # the predictions are fixed: no NV-NV rows


def test_left_lane_nv_has_no_ego_binaries_and_the_ego_never_enters_its_lane():
    sc = SC.replace(ego_mpc={"N": 6})
    m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0, 16.0], nv_lanes=(1, 2))
    assert m.K1 == 1 and m._slices["beta"].stop - m._slices["beta"].start == m.N
    assert m.left_band is not None
    # A car beside the ego in the left lane changes nothing while the ego stays in lane <= 1:
    x_nv = np.array([[200.0, 14.0, 0.0], [3.0, 14.0, 0.0]])
    upd = m.update(0.0, [0, 14, 0, 0.6, 0.8], x_nv, 1, None, 0.0, x_nv[:, 0])
    res = _solve(m, upd)
    assert res.is_success()
    plan = m.unpack(res.get_x_val(), 0.0)
    assert plan.beta.shape == (2, m.N) and np.all(plan.beta[1] == 0)
    # ... and the rows hold the body out of the left lane on the sub-step grid: a lateral
    # state that must overshoot into the left lane (fast towards it) is infeasible with a
    # left-lane NV and feasible without one.
    fast = [0, 14, 0, 1.0, 1.6]
    fine = m.lateral_fine(np.array(fast[3:]), 1)
    assert fine.max() > m.l_left  # every lane sequence overshoots
    m.update(0.0, fast, x_nv, 1, None, 0.0, x_nv[:, 0])
    assert solve(m.prog, backend="bnb").status == "infeasible"
    m1 = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0])
    upd1 = m1.update(0.0, fast, x_nv[:1], 1, None, 0.0, x_nv[:1, 0])
    assert _solve(m1, upd1).is_success()


def test_shifted_guess_shifts_every_nvs_blocks(two_nv):
    m = two_nv
    x_nv = np.array([[45.0, 14.0, 0.3], [20.0, 15.0, -0.2]])
    upd = m.update(0.0, [10, 13, 0.5, 0, 0], x_nv, 0, None, 0.0, x_nv[:, 0])
    plan = m.unpack(_solve(m, upd).get_x_val(), 0.0)
    shifted = m.unpack(m.shifted_guess(plan), 0.4)
    np.testing.assert_array_equal(shifted.nv_states[:, :-1], plan.nv_states[:, 1:])
    np.testing.assert_array_equal(shifted.nv_states[:, -1], plan.nv_states[:, -1])
    np.testing.assert_array_equal(shifted.nv_inputs[:, :-1], plan.nv_inputs[:, 1:])
    np.testing.assert_array_equal(shifted.beta[:, :-1], plan.beta[:, 1:])
    np.testing.assert_array_equal(shifted.ego_states[:-1], plan.ego_states[1:])
    x = m.shifted_guess(plan)
    m.set_nv_states(x, plan.nv_states)
    np.testing.assert_array_equal(m.nv_states_of(x), plan.nv_states)
