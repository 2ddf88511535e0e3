"""The joint MIQP with K NVs: at K = 1 it is today's program; its K-NV rows mean what they say."""

import json

import numpy as np
import pytest

from aimpc_drake.formulations.joint_miqp import MAX_NVS, NV_U_REG, JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import extract, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from tests.helpers import REPO_ROOT

SC = load_scenario("A")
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
def test_k1_gives_the_single_nv_plans_recorded_before_the_k_nv_formulation(case):
    """Recorded plans of the single-NV program (closed-loop states of A, B, C; joint, CV and CA;
    tests/formulations/data/make_k1_reference.py): both forms of the program (a float
    ``nv_v_ref`` and K = 1) give them, and both are the same matrices."""
    r = _reference_cases()[case]
    sc = load_scenario(r["scenario"])
    inputs = {k: (np.array(v) if isinstance(v, list) else v) for k, v in r["inputs"].items()}
    single = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nv_v_ref, r["mode"])
    k_form = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [sc.nv_v_ref], r["mode"])
    assert single.single and not k_form.single and k_form.K == 1
    u1 = single.update(**inputs)
    uk = k_form.update(**_k_form(inputs))
    d1, dk = extract(single.prog), extract(k_form.prog)
    for f in ("q", "l", "u", "xl", "xu", "binary"):
        np.testing.assert_array_equal(getattr(d1, f), getattr(dk, f))
    assert (d1.P != dk.P).nnz == 0 and (d1.A != dk.A).nnz == 0 and d1.c == dk.c
    for m, u in ((single, u1), (k_form, uk)):
        res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(u))
        assert res.status == r["status"] == "optimal"
        assert res.get_optimal_cost() == pytest.approx(r["cost"], rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(res.get_x_val(), r["x"], rtol=0, atol=1e-7)
    plan1, plank = single.unpack(r["x"], 0.0), k_form.unpack(r["x"], 0.0)
    assert plan1.nv_states.shape == (sc.ego_mpc.N + 1, 3)
    assert plank.nv_states.shape == (1, sc.ego_mpc.N + 1, 3)
    np.testing.assert_array_equal(plank.nv_states[0], plan1.nv_states)
    np.testing.assert_array_equal(plank.beta[0], plan1.beta)
    # The record replays the call in its own shapes.
    assert np.shape(u1.inputs()["x_nv"]) == (3,) and np.shape(uk.inputs()["x_nv"]) == (1, 3)
    assert u1.x_nv.shape == uk.x_nv.shape == (1, 3)


@pytest.mark.parametrize("kwargs,match", [
    (dict(nv_v_ref=[16.0] * (MAX_NVS + 1)), "nv_v_ref"),
    (dict(nv_v_ref=[]), "nv_v_ref"),
    (dict(nv_v_ref=[16.0, np.nan]), "nv_v_ref"),
    (dict(nv_v_ref=[16.0, 16.0], nv_lanes=(1, 3)), "nv_lanes"),
    (dict(nv_v_ref=[16.0, 16.0], nv_lanes=(1,)), "nv_lanes"),
    (dict(nv_v_ref=16.0, nv_lanes=(2,)), "nv_lanes"),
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
    single = JointMiqp(SC.vehicle, SC.road, SC.ego_mpc, 16.0)
    with pytest.raises(ValueError, match="x_nv shape"):
        single.update(0.0, x_ego, [[10, 12, 0]], 0)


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
