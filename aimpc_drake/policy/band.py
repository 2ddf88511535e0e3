"""The band guard: the ego's body is in the target lane's band, not clear, ahead of a target-lane
follower that could not stop behind it, only while the commit to the merge ahead is available
(docs/safety.md, section 6, "The band guard").

The body is *committed* to the band when, from its lateral state, the lane command 0 held from
now on still takes it past l_in (:func:`committed`): no command can keep it out any more.  With
the nearest target-lane NV behind the ego a follower that does not absorb the ego's braking
(:func:`traffic.follower_absorbs`), the guard filters the command the controller applies (a
plan's first command or the ladder's):

* **entry**: a command whose lane command commits the body during the coming period is applied
  only if the commit (full acceleration, lane command 1) is available after it -- the ego's body
  wholly ahead of the follower now, the leader (if any) not capping full acceleration, and the
  held commit clear of the acceleration lane before its end from the state after the period --;
  otherwise its lane command becomes 0 (the acceleration command is kept: the ramp-end rows and
  rules do not depend on the lane command while the ego is not clear);
* **hold**: with the body committed, not clear, and the commit available now, a command after
  which the commit is no longer available is replaced by the commit itself.

Holding the commit keeps it available at the next sample (a smaller held u, u_max falling with
v, only reaches the end later; the lateral motion does not depend on u), so once the body is
committed in front of such a follower the ego speeds away and clears the acceleration lane before
its end instead of braking for the end in front of the follower.  Without a target-lane NV behind
the ego, with one that absorbs, or with one that is unknown, the command is unchanged.
"""

from __future__ import annotations

import numpy as np

from ..formulations.joint_miqp import JointMiqp
from ..models import lateral_path, lateral_state
from ..stopping import propagate
from .fallback import lateral_peak
from .traffic import follower_absorbs, follower_behind, leader_ahead, leader_cap

SUB_STEPS = 8  # lateral sub-steps per period on which the entry is looked for (docs/safety.md 2 (i))


def committed(miqp: JointMiqp, l: float, r: float) -> bool:
    """Whether the body goes past l_in even if the lane command 0 is held from now on."""
    return lateral_peak(miqp.vehicle, l, r, 0.0) > miqp.l_in


def _after(miqp: JointMiqp, x_ego, command) -> tuple[float, float, float, float, float]:
    """The ego's state one period after ``command`` is held from ``x_ego`` (exact models)."""
    s, v, a, l, r = (float(x) for x in x_ego[:5])
    s1, v1, a1 = propagate(s, v, a, float(command[0]), miqp.dt, miqp.vehicle.tau_s)
    l1, r1 = lateral_state(miqp.vehicle, l, r, float(command[1]), miqp.dt)
    return float(s1), max(float(v1), 0.0), float(a1), l1, r1


def commit_available(miqp: JointMiqp, s: float, v: float, a: float, l: float, r: float) -> bool:
    """Whether the commit (u_max(v) and lane command 1, held) clears the acceleration lane before
    the ego's front reaches its end (``JointMiqp.clear_before_end``)."""
    return miqp.clear_before_end(s, v, a, l, r, 1.0, miqp.vehicle.u_max(v))


def band_guard(miqp: JointMiqp, x_ego: np.ndarray, x_nv: np.ndarray | None, nv_lanes,
               target_lane: int, command: tuple[float, float], from_plan: bool = True
               ) -> tuple[tuple[float, float], str]:
    """The command to apply instead of ``command`` (module docstring) and a note ("" when it is
    unchanged).  ``from_plan``: ``command`` is a plan's first command (solved or shifted), whose
    way-out row at step 1 holds; only such a command has its entry filtered (the ladder enters
    the band from outside only by its own commit, ``fallback.commit_ahead``)."""
    if x_nv is None or not np.all(np.isfinite(x_ego[:5])):
        return command, ""
    s, v, a, l, r = (float(x) for x in x_ego[:5])
    if l >= miqp.l_clear:
        return command, ""
    follower = follower_behind(x_ego, x_nv, nv_lanes, target_lane)
    if (follower is None or not np.all(np.isfinite(follower))
            or follower_absorbs(miqp, x_ego, follower)):
        return command, ""
    veh = miqp.vehicle
    leader = leader_ahead(x_ego, x_nv, nv_lanes, target_lane)
    full = veh.u_max(v)
    uncapped = (leader is None or not np.all(np.isfinite(leader))
                or leader_cap(miqp, x_ego, leader) >= full)
    x1 = _after(miqp, x_ego, command)
    if not committed(miqp, l, r):
        if command[1] < 0.5 or not from_plan or x1[3] >= miqp.l_clear:
            return command, ""
        path = lateral_path(veh, l, r, float(command[1]), miqp.dt / SUB_STEPS, SUB_STEPS)
        if not (path.max() > miqp.l_in or committed(miqp, x1[3], x1[4])):
            return command, ""
        if (uncapped and s - float(follower[0]) > veh.length_m
                and commit_available(miqp, *x1)):
            return command, ""
        return ((float(command[0]), 0.0),
                f"band guard: entry refused ({float(follower[0]) - s:.1f} m to a follower that "
                f"does not absorb, no commit after the period)")
    if not (uncapped and commit_available(miqp, s, v, a, l, r)):
        return command, ""
    if command[1] > 0.5 and commit_available(miqp, *x1):
        return command, ""
    return ((full, 1.0), f"band guard: commit held ({float(follower[0]) - s:.1f} m to a "
                         f"follower that does not absorb)")
