"""The K-NV safe stop between a target-lane leader and a follower (policy/traffic.py): on the
states where the nearest-NV rule braked for the leader in front of a follower that could not
stop behind it (the follower then rear-ended the ego, or passed it while its body was in the
lane band), the ego speeds away from the follower as fast as the leader allows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from aimpc_drake.following import follow_margin
from aimpc_drake.params import load_scenario, scenario_from_dict
from aimpc_drake.policy import fallback, traffic
from aimpc_drake.safety_measures import safety_checks
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.stopping import propagate, stop_command
from aimpc_drake.systems.ego_controller import AimpcController

SW0153 = Path(__file__).resolve().parents[1] / "results/switching_study/scenarios/sw0153.yaml"
# Scenario 11 of the K > 1 random study (analysis/knv_random_study.py, seed 20261224).
KNV11 = {"name": "knv11", "road": {"ramp_end_m": 84.0},
         "ego_mpc": {"gap_m": 2.82, "v_ref_m_s": 16.19}, "nv_mpc": {"ellipse_a_m": 11.09},
         "initial": {"ego_v0_m_s": 14.76},
         "nvs": [{"lane": 1, "offset_m": 4.07, "v0_m_s": 11.76, "q": [0.63, 0.1921, 0.1779],
                  "v_ref_m_s": 19.38, "model": "qcqp"},
                 {"lane": 1, "offset_m": -23.43, "v0_m_s": 16.97,
                  "q": [0.1442, 0.2762, 0.5796], "v_ref_m_s": 17.62, "model": "qcqp"},
                 {"lane": 1, "offset_m": -39.99, "v0_m_s": 9.55,
                  "q": [0.5318, 0.2403, 0.2279], "v_ref_m_s": 15.32, "model": "aggressive"}]}


def _scenario(which):
    return load_scenario(SW0153) if which == "sw0153" else scenario_from_dict(KNV11)


# The first safe-stop step of each run (cv, backend bnb): the ego astride the lane line (sw0153,
# t = 5.6 s) or entering the band (knv11, t = 4.0 s), the nearest NV the leader ahead, a faster
# follower behind that cannot stop behind an ego braking at u_min.
STATES = {
    "sw0153": (np.array([78.00142737216402, 10.566889823640372, -2.7420591157029763,
                         0.49667106330011124, 0.3218640900957698]),
               np.array([[90.61077895944298, 16.049215377698573, 1.179775522905073],
                         [59.45166703766005, 16.000000000343487, 0.048259222755124405]])),
    "knv11": (np.array([58.63846138948775, 13.210636581568874, -1.16236384180135,
                        0.3764328715820275, 0.3857024624183993]),
              np.array([[73.24923156551993, 23.111398613483072, 2.497650833813145],
                        [44.006010036430354, 17.780319495967596, 0.2940897134496777],
                        [5.938156347530555, 13.307296915692962, 0.6785114070466529]])),
}


@pytest.fixture(scope="module")
def miqps():
    return {w: AimpcController.from_scenario(_scenario(w), method="cv", backend="bnb").miqp
            for w in STATES}


@pytest.mark.parametrize("which", list(STATES))
def test_between_leader_and_follower_the_ego_speeds_away_within_the_leader_cap(miqps, which):
    m = miqps[which]
    x_ego, x_nv = STATES[which]
    veh, dt = m.vehicle, m.dt
    lanes = [1] * len(x_nv)
    leader = traffic.leader_ahead(x_ego, x_nv, lanes, 1)
    follower = traffic.follower_behind(x_ego, x_nv, lanes, 1)
    np.testing.assert_array_equal(leader, x_nv[0])
    np.testing.assert_array_equal(follower, x_nv[1])
    # The nearest-NV rule reacts to the leader and brakes as hard as it can ...
    near = fallback.nearest_nv(x_ego, x_nv, lanes, 1)
    np.testing.assert_array_equal(near, x_nv[0])
    u_old, _ = fallback.safe_command(m, x_ego, near)
    assert u_old == pytest.approx(float(stop_command(x_ego[1], x_ego[2], veh, dt)))
    # ... in front of a follower that cannot stop behind that.
    assert not traffic.follower_absorbs(m, x_ego, follower)
    u, lane = traffic.safe_command(m, x_ego, x_nv, lanes, 1)
    assert u > 0.0 and lane == 1.0                      # it commits to the merge ahead
    assert (u, lane) == fallback.safe_command(m, x_ego, follower)  # the follower's rule,
    s1, v1, a1 = propagate(*x_ego[:3], u, dt, veh.tau_s)           # and (I) behind the leader
    assert follow_margin((float(s1), float(v1), float(a1)), leader, veh, dt,
                         traffic.spacing_behind(m), delay=dt) >= 0.0


def test_a_follower_that_can_absorb_the_hard_stop_changes_nothing(miqps):
    m = miqps["sw0153"]
    x_ego, x_nv = STATES["sw0153"]
    far = x_nv.copy()
    far[1] = [x_ego[0] - 60.0, 12.0, 0.0]
    assert traffic.follower_absorbs(m, x_ego, far[1])
    u, _ = traffic.safe_command(m, x_ego, far, [1, 1], 1)
    assert u == pytest.approx(float(stop_command(x_ego[1], x_ego[2], m.vehicle, m.dt)))
    # A faster car in the next lane behind is no follower.
    assert traffic.follower_behind(x_ego, x_nv, [1, 2], 1) is None
    assert traffic.safe_command(m, x_ego, x_nv, [1, 2], 1) == fallback.safe_command(
        m, x_ego, x_nv[0])


@pytest.mark.parametrize("which", list(STATES))
def test_the_closed_loops_have_no_collision_and_no_intrusion(which):
    sc = _scenario(which)
    r = run_closed_loop(sc, "cv", backend="bnb", hindrance=False, time_limit_s=30.0)
    checks = [safety_checks(sc, r.t, r.ego, r.nv[j], r.command[:, 0])
              for j, n in enumerate(sc.nvs) if n.lane == sc.road.nv_lane]
    assert not any(c["collision"] or c["lane_band_intrusion"] for c in checks)
    assert r.metrics.merged and not r.metrics.nv_collision
