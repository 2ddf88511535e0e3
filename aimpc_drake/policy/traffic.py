"""The safe stop among K NVs: the one-NV rule of :mod:`aimpc_drake.policy.fallback`, kept
behind the target-lane car ahead.

With several NVs in the target lane, the NV the one-NV rule reacts to
(:func:`fallback.nearest_nv`) may be the one *behind* the ego while another is close *ahead*:
speeding away from the first (``fallback.ahead_in_band``, ``commit_ahead``) then drives into the
second.  :func:`safe_command` takes the one-NV rule's command and, whenever the ego's body is in
(or entering) the target lane's band with a target-lane NV ahead of it, lowers the acceleration
command to the largest one after which the ego can still stop behind that leader if it brakes at
its limit (the condition (I) of :mod:`aimpc_drake.following`, with the bodies' length plus the
between-sample bound as spacing); the hard stop if none does.

Lowering u keeps the one-NV rule's ramp-end arguments (docs/safety.md, section 1 (d)): a smaller
held u reaches the ramp end later and moves the car laterally the same, and the hard stop's end
only moves back.  With one NV the command is the one-NV rule's: a leader exists only when the
nearest NV is ahead, where that rule already applies the hard stop, the smallest command.
NVs in another lane than the target lane are never entered and change nothing.

Between a leader and a follower, when the follower could not stop behind the ego if the ego
braked at its limit (:func:`follower_absorbs`), braking for the leader puts the ego in front of
a car that reaches it: the one-NV rule then reacts to the follower (speed away, commit to the
merge, or the verified ramp stop) and is capped by the leader as above (docs/safety.md,
section 6).
"""

from __future__ import annotations

import math

import numpy as np

from ..following import follow_margin
from ..formulations.joint_miqp import JointMiqp
from ..stopping import min_speed_in_period, propagate, stop_command
from .fallback import lateral_peak, nearest_nv, safe_command as one_nv_command

CAP_BISECTIONS = 12  # bisection steps for the capped command: (u_max - u_min) / 4096 < 3 mm/s^2


def leader_ahead(x_ego: np.ndarray, x_nv: np.ndarray, nv_lanes, target_lane: int
                 ) -> np.ndarray | None:
    """The target-lane NV nearest ahead of the ego's centre (None if there is none)."""
    s = float(x_ego[0])
    ahead = [np.asarray(x, float) for x, lane in zip(np.asarray(x_nv, float), nv_lanes)
             if lane == target_lane and float(x[0]) > s]
    return min(ahead, key=lambda x: float(x[0])) if ahead else None


def follower_behind(x_ego: np.ndarray, x_nv: np.ndarray, nv_lanes, target_lane: int
                    ) -> np.ndarray | None:
    """The target-lane NV nearest behind (or beside) the ego's centre (None if there is none)."""
    s = float(x_ego[0])
    behind = [np.asarray(x, float) for x, lane in zip(np.asarray(x_nv, float), nv_lanes)
              if lane == target_lane and float(x[0]) <= s]
    return max(behind, key=lambda x: float(x[0])) if behind else None


def follower_absorbs(miqp: JointMiqp, x_ego: np.ndarray, follower: np.ndarray) -> bool:
    """Whether ``follower`` can still stop behind the ego if the ego brakes at its limit from
    now on: (I) of :mod:`aimpc_drake.following` with the ego as the leader, after the
    follower's response time of one period at its largest admissible command (its command for
    this period was chosen before it sees the ego's), with the spacing of
    :func:`spacing_behind`."""
    veh, dt = miqp.vehicle, miqp.dt
    s, v, a = (float(x) for x in follower[:3])
    s1, v1, a1 = propagate(s, v, a, veh.u_max(max(v, 0.0)), dt, veh.tau_s)
    return follow_margin((float(s1), max(float(v1), 0.0), float(a1)), x_ego[:3], veh, dt,
                         spacing_behind(miqp), delay=dt) >= 0.0


def spacing_behind(miqp: JointMiqp) -> float:
    """Centre-to-centre spacing the ego keeps behind a leader at the samples [m]: L plus the
    largest departure of the gap from its interpolation between samples, A dt^2 / 8
    (docs/safety.md, section 2 (ii)), so the bodies stay apart in continuous time."""
    return miqp.entry.spacing  # the entry rows keep the same (formulations/entry_rows.py)


def leader_cap(miqp: JointMiqp, x_ego: np.ndarray, leader: np.ndarray) -> float:
    """The largest held acceleration command (at most u_max(v), at least the hard stop) after
    which the ego still satisfies (I) behind ``leader`` one period later; the hard stop if even
    that does not."""
    veh, dt = miqp.vehicle, miqp.dt
    s, v, a = (float(x) for x in x_ego[:3])
    hard = float(stop_command(v, a, veh, dt))
    spacing = spacing_behind(miqp)

    def ok(u: float) -> bool:
        if min_speed_in_period(v, a, u, dt, veh.tau_s) < 0.0:
            return False
        s1, v1, a1 = propagate(s, v, a, u, dt, veh.tau_s)
        return follow_margin((float(s1), max(float(v1), 0.0), float(a1)), leader, veh, dt,
                             spacing, delay=dt) >= 0.0

    top = max(veh.u_max(max(v, 0.0)), hard)
    if ok(top):
        return top
    if not ok(hard):
        return hard
    lo, hi = hard, top
    for _ in range(CAP_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def safe_command(miqp: JointMiqp, x_ego: np.ndarray, x_nv: np.ndarray | None, nv_lanes,
                 target_lane: int) -> tuple[float, float]:
    """The safe stop against K NVs (module docstring): ``x_nv`` (K, 3) as observed (None or a
    non-finite target-lane NV: unknown, the one-NV rule's answer for an unknown NV)."""
    near = nearest_nv(x_ego, x_nv, nv_lanes, target_lane)
    if near is None or not np.all(np.isfinite(x_ego[:5])):
        return one_nv_command(miqp, x_ego, near)
    leader = leader_ahead(x_ego, x_nv, nv_lanes, target_lane)
    if leader is None:
        return one_nv_command(miqp, x_ego, near)
    l, r = float(x_ego[3]), float(x_ego[4])
    in_band = l > miqp.l_in or (math.isfinite(r) and lateral_peak(
        miqp.vehicle, l, r, float(1 if l > 0.5 else 0)) > miqp.l_in)
    if not in_band:
        return one_nv_command(miqp, x_ego, near)
    # Between a leader and a follower: if the follower could not stop behind a hard stop, react
    # to the follower (speed away, commit, or the verified ramp stop), as fast as the leader
    # allows, instead of braking for the leader (docs/safety.md, section 6).
    follower = follower_behind(x_ego, x_nv, nv_lanes, target_lane)
    if (follower is not None and float(near[0]) > float(x_ego[0])
            and not follower_absorbs(miqp, x_ego, follower)):
        near = follower
    u, lane = one_nv_command(miqp, x_ego, near)
    return (min(u, leader_cap(miqp, x_ego, leader)), lane)
