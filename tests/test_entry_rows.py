"""The entry rows (E) of the joint MIQP (formulations/entry_rows.py, docs/safety.md section 6):
the ego's body enters the target lane's band ahead of an NV only where that NV can stop behind
the ego's hard stop.  The rows imply the follower test of the safe stop, bind on a hand-made
state (the structured search agrees with enumeration there), and the K > 1 random-study run
whose ego entered in front of such a follower and then aborted has no intrusion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aimpc_drake.formulations.entry_rows import EntryRows, entry_periods, sequence_link
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario, scenario_from_dict
from aimpc_drake.policy import traffic
from aimpc_drake.safety_measures import safety_checks
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from aimpc_drake.solvers.merge_instances import enumerate_optimum

# Scenario 836 (aimpc, observation faults) of the K > 1 random study (analysis/knv_random_study.py,
# seed 20261224): the ego's body entered the band between a leader and a follower that could not
# stop behind a hard stop, then aborted for the ramp end beside the follower.
_Q = "qcqp"
KNV836 = {"name": "knv836", "road": {"ramp_end_m": 84.4},
          "ego_mpc": {"gap_m": 2.15, "v_ref_m_s": 15.19, "entry_periods": 15}, "nv_mpc": {"ellipse_a_m": 11.89},
          "initial": {"ego_v0_m_s": 7.03},
          "nvs": [{"lane": 1, "offset_m": 10.71, "v0_m_s": 10.93, "q": [0.0322, 0.0357, 0.9321],
                   "v_ref_m_s": 16.75, "model": _Q},
                  {"lane": 1, "offset_m": -21.95, "v0_m_s": 16.04, "q": [0.1162, 0.3068, 0.577],
                   "v_ref_m_s": 18.43, "model": _Q},
                  {"lane": 1, "offset_m": -50.66, "v0_m_s": 13.58,
                   "q": [0.1388, 0.8399, 0.0213], "v_ref_m_s": 19.07, "model": _Q},
                  {"lane": 1, "offset_m": -79.59, "v0_m_s": 19.31,
                   "q": [0.3676, 0.3905, 0.2419], "v_ref_m_s": 16.09, "model": _Q}],
          "faults": {"obs_noise": {"rate": 0.05, "seed": 491162227},
                     "obs_drop": {"rate": 0.05, "seed": 781311495},
                     "obs_hold": {"rate": 0.05, "seed": 126031667}}}



@pytest.fixture(scope="module")
def sc():
    return load_scenario("A")


def _rows_hold(en: EntryRows, x_e, x_n, t_e: float) -> bool:
    """The rows (E) of an entry in a period that starts at the states x_e (ego), x_n (NV)."""
    E, e0 = en.ego(t_e)
    n = en.grid_size(float(x_n[1]), float(x_n[2]))
    lhs = E[:n] @ x_e + e0[:n] - (en.F[:n] @ x_n + en.f0[:n])
    return bool(np.all(lhs >= en.margin))


def test_the_rows_imply_that_the_follower_absorbs(sc):
    """Wherever (E) holds, the NV can stop behind the ego braking at its limit from the entry
    sample on, after a period at its largest command (traffic.follower_absorbs, exact flow on a
    fine grid); over random states, with both verdicts of (E) represented."""
    m = JointMiqp.from_scenario(sc, "cv")
    en = m.entry
    rng = np.random.default_rng(7)
    n_hold = n_fail = 0
    for _ in range(300):
        x_e = np.array([rng.uniform(10, 40), rng.uniform(0, 25), rng.uniform(-5, 3.5), 0.2, 0])
        x_n = np.array([rng.uniform(-20, 10), rng.uniform(0, 25), rng.uniform(-5, 3.5)])
        t_e = en.ego_stop_grid(float(rng.uniform(0, 25)), float(rng.uniform(-5, 3.5)))
        if not _rows_hold(en, x_e[:3], x_n, t_e):
            n_fail += 1
            continue
        n_hold += 1
        assert traffic.follower_absorbs(m, x_e, x_n)
    assert n_hold >= 20 and n_fail >= 20


def test_no_entry_rows_in_front_of_a_lone_nv(sc):
    """The rows are on for a target-lane NV only where another target-lane NV is ahead of it:
    in front of a lone NV (K = 1, or the front NV of the lane) the ego may enter and speed
    away (the one-NV safe stop), so K = 1 programs are the paper's."""
    x_ego = np.array([30.0, 12.0, 0.0, 0.1, 0.2])
    s = sc.replace(ego_mpc={"entry_periods": 15}, road={"ramp_end_m": 400.0})
    m = JointMiqp.from_scenario(s, "cv")
    up = m.update(0.0, x_ego, np.array([[12.0, 17.0, 0.0]]), 1)
    assert not up.entry_need.any() and up.entry.any()
    m2 = JointMiqp(s.vehicle, s.road, s.ego_mpc, [16.0, 16.0], "cv", nv_lanes=(1, 1))
    up2 = m2.update(0.0, x_ego, np.array([[200.0, 16.0, 0.0], [12.0, 17.0, 0.0]]), 1)
    assert up2.entry_need[1].any() and not up2.entry_need[0].any()


def test_entry_periods_and_sequence_link():
    """The first touching period of each run; the affine indicator equals it on every
    single-switch lane sequence, for both applied commands."""
    touch = np.array([[0, 1, 1, 0, 1], [0, 0, 1, 1, 1], [1, 1, 0, 0, 0], [0, 0, 0, 0, 0],
                      [0, 0, 0, 0, 1], [0, 0, 0, 1, 1]], bool)
    ent = entry_periods(touch, in_band_now=False)
    assert ent[0].tolist() == [False, True, False, False, True]
    assert ent[2].tolist() == [True, False, False, False, False]
    assert not entry_periods(touch, in_band_now=True)[2, 0]
    N = touch.shape[1]
    for pre in (0, 1):
        c, c0 = sequence_link(ent, pre)
        for j in range(N + 1):
            ul = np.where(np.arange(N) >= j, 1 - pre, pre).astype(float)
            assert np.allclose(c @ ul + c0, ent[j])


def _entering_state(m, v_follower):
    """The ego at l = 0.1 moving towards the lane line, 18 m ahead of a target-lane NV: it
    stays out of the band only if it returns now (lane command 0 at step 0).  A leader far
    ahead in the same lane (NV 1, listed first) puts the ego between a leader and that NV: the
    rows are on for it (in front of a lone NV they are off)."""
    x_ego = np.array([30.0, 12.0, 0.0, 0.1, 0.2])
    x_nv = np.array([[200.0, 16.0, 0.0], [12.0, v_follower, 0.0]])
    return dict(t0=0.0, x_ego=x_ego, x_nv=x_nv, ul_applied=1, alpha=None, ego_s_ref0=0.0,
                nv_s_ref0=x_nv[:, 0])


def _rows_off(m):
    for c in m.entry_rows:
        b = c.evaluator()
        b.set_bounds(np.full(b.num_constraints(), -np.inf), b.upper_bound())


@pytest.mark.parametrize("v_follower", [17.0, 8.0])
def test_the_rows_bind_and_the_search_is_exact(sc, v_follower):
    """A fast NV 18 m behind (17 m/s, does not absorb): the rows change the optimum and the plan
    keeps the body out of the band in front of it over the first two periods; a slow one
    (8 m/s):
    the rows change nothing and the ego enters.  Both: structured bnb = enumeration."""
    s = sc.replace(ego_mpc={"N": 4, "entry_periods": 4}, road={"ramp_end_m": 400.0})
    m = JointMiqp(s.vehicle, s.road, s.ego_mpc, [16.0, 16.0], "cv", nv_lanes=(1, 1))
    st = _entering_state(m, v_follower)
    off = JointMiqp(s.vehicle, s.road, dataclasses.replace(sc.ego_mpc, N=4), [16.0, 16.0], "cv",
                    nv_lanes=(1, 1))
    assert not off.update(**st).entry_need.any()  # the default: ego_mpc.entry_periods = 0
    upd = m.update(**st)
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    best, _ = enumerate_optimum(m, st["ul_applied"])
    assert res.status == "optimal" and res.get_optimal_cost() == pytest.approx(best, rel=1e-6)
    plan = m.unpack(res.get_x_val(), 0.0)
    fine = m.lateral_fine(st["x_ego"][3:5], 1)
    seq = int(np.flatnonzero(plan.ego_inputs[:, 1] != 1)[0]) if np.any(
        plan.ego_inputs[:, 1] != 1) else m.N
    enters_now = bool(fine[seq, :2].max() > m.l_in)
    _rows_off(m)
    best_off, _ = enumerate_optimum(m, st["ul_applied"])
    if v_follower > 12.0:
        assert not traffic.follower_absorbs(m, st["x_ego"], st["x_nv"][1])
        assert not enters_now
        assert best > best_off + 1e-6
    else:
        assert traffic.follower_absorbs(m, st["x_ego"], st["x_nv"][1])
        assert enters_now
        assert best == pytest.approx(best_off, rel=1e-9)


@pytest.mark.parametrize("data,method", [(KNV836, "aimpc")])
def test_the_study_run_that_entered_in_front_of_a_follower_has_no_intrusion(data, method):
    s = scenario_from_dict(data)
    r = run_closed_loop(s, method, backend="bnb", hindrance=False, time_limit_s=30.0)
    for j, n in enumerate(s.nvs):
        if n.lane == s.road.nv_lane:
            c = safety_checks(s, r.t, r.ego, r.nv[j], r.command[:, 0])
            assert not (c["collision"] or c["lane_band_intrusion"] or c["ramp_overrun"])
    assert not r.metrics.nv_collision


@pytest.mark.slow
def test_structured_bnb_is_exact_with_the_entry_rows_on_random_states(sc):
    """Random two-NV states (the ego entering between them in some), rows on every period:
    the structured search's status and optimum are exhaustive enumeration's, and some state
    has entry rows on (the check is not vacuous)."""
    from aimpc_drake.solvers.merge_instances import random_state

    s = sc.replace(ego_mpc={"N": 3, "entry_periods": 3})
    m = JointMiqp(s.vehicle, s.road, s.ego_mpc, [16.0, 16.0], "joint", nv_lanes=(1, 1))
    handler = StructuredMergeBnb(m)
    rng = np.random.default_rng(5)
    with_rows = 0
    for _ in range(6):
        st = random_state(rng, m)
        st["x_ego"][3:5] = (0.1, 0.2)         # moving towards the lane line
        X = st["x_nv"]
        X[0, 0] = st["x_ego"][0] + rng.uniform(10.0, 30.0)   # a leader ahead of the ego
        X[1, 0] = st["x_ego"][0] - rng.uniform(8.0, 25.0)    # and the NV it enters in front of
        st["nv_s_ref0"] = X[:, 0] - m.nv_v_refs * st["t0"]
        upd = m.update(**st)
        with_rows += bool(upd.entry_need.any())
        res = solve(m.prog, backend="bnb", structured=handler.bound(upd))
        best, _ = enumerate_optimum(m, st["ul_applied"])
        if np.isfinite(best):
            assert res.status == "optimal", res.detail
            assert res.get_optimal_cost() == pytest.approx(best, rel=1e-6, abs=1e-6)
        else:
            assert res.status == "infeasible", res.detail
    assert with_rows >= 2
