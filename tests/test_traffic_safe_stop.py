"""The safe stop among K NVs (policy/traffic.py): a leader and a follower in the target lane and
a car in the next lane, on states where the one-NV rule (the nearest NV) drives into the car
ahead."""

from __future__ import annotations

import numpy as np
import pytest

from aimpc_drake.following import follow_margin
from aimpc_drake.params import load_scenario
from aimpc_drake.policy import fallback, traffic
from aimpc_drake.stopping import propagate, stop_command
from aimpc_drake.systems.ego_controller import AimpcController

SC = load_scenario("platoon")
VEH, DT = SC.vehicle, SC.dt_s
LANES = (1, 1, 2)   # NV 1 ahead and NV 2 behind in the target lane, NV 3 in the next lane


@pytest.fixture(scope="module")
def miqp():
    sc = SC.replace(nvs=(SC.nvs[0], SC.nvs[1], SC.nvs[2].__class__(lane=2, offset_m=0.0)))
    return AimpcController.from_scenario(sc, method="cv", backend="bnb").miqp


# The ego's body in the target lane (l 0.8), 6 m ahead of NV 2 (the nearest NV), 16 m behind a
# slower NV 1, from where it can still stop behind NV 1 (margin 5.3 m): one period of speeding
# away from NV 2 (the one-NV rule, u_max) leaves it unable to (margin -4.4 m).
STATES = [
    (np.array([30.0, 14.0, 0.0, 0.8, 0.0]),
     np.array([[46.0, 12.0, 0.0], [24.0, 14.0, 0.0], [30.0, 20.0, 0.0]])),
    # Entering (l 0.3, moving left), ahead of a faster NV 2 and behind a braking NV 1.
    (np.array([50.0, 15.0, 0.5, 0.3, 0.4]),
     np.array([[70.0, 12.0, -2.0], [43.0, 17.0, 0.0], [80.0, 14.0, 0.0]])),
]


def _next_margin(x_ego, u, leader, miqp):
    s1, v1, a1 = propagate(*x_ego[:3], u, DT, VEH.tau_s)
    return follow_margin((float(s1), max(float(v1), 0.0), float(a1)), leader, VEH, DT,
                         traffic.spacing_behind(miqp), delay=DT)


@pytest.mark.parametrize("x_ego, x_nv", STATES)
def test_the_nearest_nv_rule_drives_into_the_car_ahead_and_the_k_nv_rule_does_not(
        miqp, x_ego, x_nv):
    near = fallback.nearest_nv(x_ego, x_nv, LANES, 1)
    np.testing.assert_array_equal(near, x_nv[1])            # the follower is the nearest
    u_old, lane_old = fallback.safe_command(miqp, x_ego, near)
    assert u_old > 0.0                                       # it speeds away from NV 2 ...
    assert _next_margin(x_ego, u_old, x_nv[0], miqp) < 0.0  # ... and cannot stop behind NV 1
    u, lane = traffic.safe_command(miqp, x_ego, x_nv, LANES, 1)
    assert follow_margin(x_ego[:3], x_nv[0], VEH, DT, traffic.spacing_behind(miqp)) >= 0.0
    assert lane == lane_old and u < u_old
    assert _next_margin(x_ego, u, x_nv[0], miqp) >= 0.0      # (I) behind NV 1 is kept
    # The gentlest such command: a little more acceleration loses (I) (unless it is u_max).
    if u < VEH.u_max(float(x_ego[1])) - 1e-3:
        assert _next_margin(x_ego, u + 0.01, x_nv[0], miqp) < 0.0


def test_one_nv_and_the_next_lane_change_nothing(miqp):
    x_ego, x_nv = STATES[0]
    # Without a leader ahead (NV 1 moved behind NV 2), the one-NV rule's command.
    alone = x_nv.copy()
    alone[0] = [10.0, 14.0, 0.0]
    assert traffic.safe_command(miqp, x_ego, alone, LANES, 1) == fallback.safe_command(
        miqp, x_ego, fallback.nearest_nv(x_ego, alone, LANES, 1))
    # The nearest NV ahead (the one-NV rule brakes hard): the same hard stop.
    ahead = x_nv.copy()
    ahead[1] = [0.0, 14.0, 0.0]
    u, _ = traffic.safe_command(miqp, x_ego, ahead, LANES, 1)
    assert u == pytest.approx(float(stop_command(14.0, 0.0, VEH, DT)))
    # A car in the next lane just ahead is never a leader.
    nxt = x_nv.copy()
    nxt[0] = [200.0, 14.0, 0.0]
    nxt[2] = [33.0, 5.0, 0.0]
    assert traffic.leader_ahead(x_ego, nxt, LANES, 1)[0] == 200.0
    # An unknown target-lane NV: the one-NV rule's answer for an unknown NV.
    bad = x_nv.copy()
    bad[0, 0] = np.nan
    assert traffic.safe_command(miqp, x_ego, bad, LANES, 1) == fallback.safe_command(
        miqp, x_ego, None)
