"""The band guard (policy/band.py, docs/safety.md section 6): on the two states of the K > 1
random study where the ego's body stood in the target lane's band, braking for the ramp end, in
front of a follower that could not stop behind it, the guard refuses the entry (scenario 836)
or holds the commit to the merge (scenario 1073), and the two closed loops have no lane-band
intrusion."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from aimpc_drake.models import lateral_state
from aimpc_drake.params import scenario_from_dict
from aimpc_drake.policy import band, traffic
from aimpc_drake.policy.fallback import lateral_peak
from aimpc_drake.safety_measures import safety_checks
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.stopping import propagate, stopping_distance
from aimpc_drake.systems.ego_controller import AimpcController

# Scenarios 836 and 1073 of the K > 1 random study (analysis/knv_random_study.py, seed 20261224).
KNV836 = {"name": "knv836", "road": {"ramp_end_m": 84.4},
          "ego_mpc": {"gap_m": 2.15, "v_ref_m_s": 15.19}, "nv_mpc": {"ellipse_a_m": 11.89},
          "initial": {"ego_v0_m_s": 7.03},
          "nvs": [{"lane": 1, "offset_m": 10.71, "v0_m_s": 10.93, "q": [0.0322, 0.0357, 0.9321],
                   "v_ref_m_s": 16.75, "model": "qcqp"},
                  {"lane": 1, "offset_m": -21.95, "v0_m_s": 16.04, "q": [0.1162, 0.3068, 0.577],
                   "v_ref_m_s": 18.43, "model": "qcqp"},
                  {"lane": 1, "offset_m": -50.66, "v0_m_s": 13.58, "q": [0.1388, 0.8399, 0.0213],
                   "v_ref_m_s": 19.07, "model": "qcqp"},
                  {"lane": 1, "offset_m": -79.59, "v0_m_s": 19.31, "q": [0.3676, 0.3905, 0.2419],
                   "v_ref_m_s": 16.09, "model": "qcqp"}],
          "faults": {"obs_noise": {"rate": 0.05, "seed": 491162227},
                     "obs_drop": {"rate": 0.05, "seed": 781311495},
                     "obs_hold": {"rate": 0.05, "seed": 126031667}}}
KNV1073 = {"name": "knv1073", "road": {"ramp_end_m": 88.1},
           "ego_mpc": {"gap_m": 2.58, "v_ref_m_s": 14.62}, "nv_mpc": {"ellipse_a_m": 13.34},
           "initial": {"ego_v0_m_s": 17.3},
           "nvs": [{"lane": 2, "offset_m": -5.45, "v0_m_s": 17.93, "q": [0.0133, 0.1794, 0.8073],
                    "v_ref_m_s": 13.54, "model": "qcqp"},
                   {"lane": 1, "offset_m": -3.31, "v0_m_s": 18.54, "q": [0.0064, 0.7687, 0.2249],
                    "v_ref_m_s": 13.39, "model": "qcqp"},
                   {"lane": 2, "offset_m": -17.78, "v0_m_s": 5.95, "q": [0.4229, 0.1672, 0.4099],
                    "v_ref_m_s": 19.97, "model": "aggressive"},
                   {"lane": 1, "offset_m": -26.3, "v0_m_s": 7.58, "q": [0.2835, 0.7028, 0.0137],
                    "v_ref_m_s": 16.06, "model": "qcqp"}]}

# What the controller saw (the step's MiqpUpdate x_ego, x_nv) and the plan's first command, in
# the runs without the guard.  836, aimpc, t = 6.4 s: the MIQP's optimum turns towards the lane
# 12.2 m ahead of a follower closing at 7.3 m/s, 16.6 m before the ramp end at 7.4 m/s (no
# merge before the end is possible).  1073, ca, t = 3.2 s: the body is already carried into the
# band (l = 0.23, r_l = 0.30), 8.0 m ahead of the lane's front NV, and the MIQP's optimum brakes
# at u_min and returns.
STATES = {
    836: ("aimpc",
          np.array([65.5607311345947, 7.410509418563585, -4.102694752806058,
                    0.17477074056828826, 0.06630199248120656]),
          np.array([[89.92644608411673, 14.248320494127887, 0.6577190005566623],
                    [72.13262927573145, 14.749523545525596, 0.35609402497269],
                    [53.37988933170357, 14.673344718163335, -3.8729797279309475],
                    [23.528634842738157, 15.971330193531857, 0.08397190344077841]]),
          (3.3517898116287057, 1.0)),
    1073: ("ca",
           np.array([52.04651537133998, 15.440893660302446, -0.859375340481511,
                     0.23042123578593862, 0.2956214627265774]),
           np.array([[48.13225994225755, 15.653450237378747, -0.5606123489498143],
                     [44.06425803181833, 13.394840027230025, -0.055761737626645186],
                     [7.492359285264652, 10.167801605120912, 1.4104645386641512],
                     [12.230953058826062, 17.16965261152261, 3.1900538836699406]]),
           (-5.000000000000003, 0.0)),
}
DATA = {836: KNV836, 1073: KNV1073}


@pytest.fixture(scope="module")
def miqps():
    return {i: AimpcController.from_scenario(scenario_from_dict(DATA[i]), method=STATES[i][0],
                                             backend="bnb").miqp for i in STATES}


def _lanes(i):
    return [n["lane"] for n in DATA[i]["nvs"]]


def test_entry_in_front_of_a_follower_that_does_not_absorb_is_refused(miqps):
    m = miqps[836]
    _, x_ego, x_nv, cmd = STATES[836]
    follower = traffic.follower_behind(x_ego, x_nv, _lanes(836), 1)
    np.testing.assert_array_equal(follower, x_nv[2])
    assert not traffic.follower_absorbs(m, x_ego, follower)
    # The plan's command commits the body to the band; no merge before the end is available.
    assert not band.committed(m, x_ego[3], x_ego[4])
    assert not band.commit_available(m, *x_ego)
    (u, lane), note = band.band_guard(m, x_ego, x_nv, _lanes(836), 1, cmd)
    assert note.startswith("band guard: entry refused")
    assert (u, lane) == (cmd[0], 0.0)                   # the acceleration command is kept
    # With lane command 0 the body never passes l_in, ...
    assert lateral_peak(m.vehicle, x_ego[3], x_ego[4], 0.0) <= m.l_in
    # ... and the way out of the ramp end after the period is the plan's (longitudinal only).
    s1, v1, a1 = propagate(*x_ego[:3], u, m.dt, m.vehicle.tau_s)
    assert s1 + stopping_distance(max(float(v1), 0.0), float(a1), m.vehicle, m.dt) <= m.s_end
    # Without the guard the plan's lane command commits the body to the band within the period.
    assert band.committed(m, *_after(m, x_ego, cmd)[3:])


def test_committed_in_front_of_a_follower_that_does_not_absorb_the_commit_is_held(miqps):
    m = miqps[1073]
    _, x_ego, x_nv, cmd = STATES[1073]
    follower = traffic.follower_behind(x_ego, x_nv, _lanes(1073), 1)
    np.testing.assert_array_equal(follower, x_nv[1])
    assert traffic.leader_ahead(x_ego, x_nv, _lanes(1073), 1) is None
    assert not traffic.follower_absorbs(m, x_ego, follower)
    assert band.committed(m, x_ego[3], x_ego[4])         # lane command 0 cannot keep it out
    assert band.commit_available(m, *x_ego, follower=follower)   # clear before the end, outrun
    (u, lane), note = band.band_guard(m, x_ego, x_nv, _lanes(1073), 1, cmd)
    assert note.startswith("band guard: commit held")
    assert (u, lane) == (m.vehicle.u_max(x_ego[1]), 1.0)
    # The MIQP's command (u_min, lane 0) loses the commit after one period; the commit keeps it.
    assert not band.commit_available(m, *_after(m, x_ego, cmd))
    assert band.commit_available(m, *_after(m, x_ego, (u, lane)))


def _after(m, x_ego, cmd):
    s1, v1, a1 = propagate(*x_ego[:3], cmd[0], m.dt, m.vehicle.tau_s)
    l1, r1 = lateral_state(m.vehicle, x_ego[3], x_ego[4], cmd[1], m.dt)
    return float(s1), max(float(v1), 0.0), float(a1), l1, r1


@pytest.mark.parametrize("i", list(STATES))
def test_a_follower_that_absorbs_changes_nothing(miqps, i):
    m = miqps[i]
    _, x_ego, x_nv, cmd = STATES[i]
    slow = x_nv.copy()
    j = 2 if i == 836 else 1
    slow[j, 0] = x_ego[0] - 40.0                        # far behind and slow: it absorbs
    slow[j, 1] = 5.0
    lanes = _lanes(i)
    follower = traffic.follower_behind(x_ego, slow, lanes, 1)
    assert traffic.follower_absorbs(m, x_ego, follower)
    assert band.band_guard(m, x_ego, slow, lanes, 1, cmd) == (cmd, "")


def _run(i, guard=True):
    data = copy.deepcopy(DATA[i])
    data["ego_mpc"]["band_guard"] = guard
    sc = scenario_from_dict(data)
    r = run_closed_loop(sc, STATES[i][0], backend="bnb", hindrance=False, time_limit_s=30.0)
    checks = [safety_checks(sc, r.t, r.ego, r.nv[j], r.command[:, 0])
              for j, n in enumerate(sc.nvs) if n.lane == sc.road.nv_lane]
    return r, checks


@pytest.mark.parametrize("i", list(STATES))
def test_the_two_study_runs_have_no_intrusion_with_the_guard(i):
    r, checks = _run(i)
    assert not any(c["lane_band_intrusion"] or c["collision"] or c["ramp_overrun"]
                   or c["reversed"] for c in checks)
    assert not r.metrics.nv_collision
    notes = " ".join(s.detail for s in r.steps)
    assert "band guard" in notes
    if i == 1073:
        assert r.metrics.merged                          # the held commit merges ahead of NV 2


@pytest.mark.slow
@pytest.mark.parametrize("i", list(STATES))
def test_without_the_guard_the_two_study_runs_intrude(i):
    _, checks = _run(i, guard=False)
    assert any(c["lane_band_intrusion"] for c in checks)


def test_the_switch_takes_true_or_false_only():
    with pytest.raises(ValueError, match="ego_mpc.band_guard"):
        scenario_from_dict({"ego_mpc": {"band_guard": 1}})
    assert not scenario_from_dict({"ego_mpc": {"band_guard": False}}).ego_mpc.band_guard


def test_a_commit_that_does_not_outrun_the_follower_is_not_held(miqps):
    """From standstill 3.9 m before the end, the commit clears the end, but a follower at 16 m/s
    16 m behind reaches the ego even if it never accelerates: no hold, the command stays; a
    follower at 6 m/s 14 m behind, which does not absorb either, is outrun: the hold acts."""
    m = miqps[1073]
    x_ego = np.array([m.s_end - 3.9, 0.0, 0.0, 0.22, 0.39])
    follower = np.array([x_ego[0] - 16.0, 16.0, 0.0])
    x_nv = np.array([[0.0, 10.0, 0.0], follower, [-50.0, 10.0, 0.0], [-80.0, 10.0, 0.0]])
    assert band.committed(m, x_ego[3], x_ego[4])
    assert not traffic.follower_absorbs(m, x_ego, follower)
    assert band.commit_available(m, *x_ego)                       # the ramp end: clear before it
    assert not band.commit_available(m, *x_ego, follower=follower)  # the follower: not outrun
    cmd = (-5.0, 0.0)
    assert band.band_guard(m, x_ego, x_nv, _lanes(1073), 1, cmd) == (cmd, "")
    # 14 m behind at 6 m/s it does not absorb either, but it is outrun: the commit is held.
    slow = np.array([x_ego[0] - 14.0, 6.0, 0.0])
    x_nv[1] = slow
    assert not traffic.follower_absorbs(m, x_ego, slow)
    assert band.commit_available(m, *x_ego, follower=slow)
    (u, lane), note = band.band_guard(m, x_ego, x_nv, _lanes(1073), 1, cmd)
    assert lane == 1.0 and u > 0.0 and note.startswith("band guard: commit held")
