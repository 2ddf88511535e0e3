"""The band guard: the ego's body is in the target lane's band, not clear, ahead of a target-lane
follower that could not stop behind it, only while the commit to the merge ahead is available
(docs/safety.md, section 6, "The band guard").

The body is *committed* to the band when, from its lateral state, the lane command 0 held from
now on still takes it past l_in (:func:`committed`): no command can keep it out any more.  The
*commit is available* when full acceleration and lane command 1, held, clear the acceleration
lane before the ego's front reaches its end and the repeated commit stays ahead of the follower
if the follower does not accelerate (:func:`commit_available`, :func:`outruns`).  With the nearest
target-lane NV behind the ego a follower that does not absorb the ego's braking
(:func:`traffic.follower_absorbs`), the guard filters the command the controller applies:

* **entry** (a plan's first command): a command whose period commits the body is applied only if
  the ego's body is wholly ahead of the follower now and the commit is available from the state
  at the period's end; otherwise its lane command becomes 0 (the acceleration command is kept:
  the plan's way-out row at step 1 does not depend on the lane command while the ego is not
  clear);
* **hold** (any command): with the body committed and the commit available now, a command after
  which the commit is no longer available is replaced by lane command 1 with the largest
  acceleration command the target-lane leader allows (:func:`traffic.leader_cap`; full
  acceleration without a leader), if the commit is still available after that.

Without a leader the replacement is the commit itself, which keeps the commit available at the
next sample (a smaller held u, u_max falling with v, only reaches the end later; the lateral
motion does not depend on u; the outrun test follows one feedback): once the body is committed in front of such a follower the ego
speeds away and clears the acceleration lane before its end instead of braking for the end in
front of the follower.  Without a target-lane NV behind the ego, with one that absorbs, or with
one that is unknown, the command is unchanged.
"""

from __future__ import annotations

import numpy as np

from ..formulations.joint_miqp import JointMiqp
from ..models import lateral_path, lateral_state
from ..stopping import propagate
from .fallback import lateral_peak
from .traffic import (follower_absorbs, follower_behind, leader_ahead, leader_cap,
                      spacing_behind)

SUB_STEPS = 8  # sub-steps per period on which the entry and the outrun are checked (safety.md 2 (i))
OUTRUN_S = 6.0  # [s] how long the commit is checked to stay ahead of the follower (the lateral
                # commit test's horizon, JointMiqp.clear_before_end)


def committed(miqp: JointMiqp, l: float, r: float) -> bool:
    """Whether the body goes past l_in even if the lane command 0 is held from now on."""
    return lateral_peak(miqp.vehicle, l, r, 0.0) > miqp.l_in


def _after(miqp: JointMiqp, x_ego, command) -> tuple[float, float, float, float, float]:
    """The ego's state one period after ``command`` is held from ``x_ego`` (exact models)."""
    s, v, a, l, r = (float(x) for x in x_ego[:5])
    s1, v1, a1 = propagate(s, v, a, float(command[0]), miqp.dt, miqp.vehicle.tau_s)
    l1, r1 = lateral_state(miqp.vehicle, l, r, float(command[1]), miqp.dt)
    return float(s1), max(float(v1), 0.0), float(a1), l1, r1


def follower_after(miqp: JointMiqp, follower: np.ndarray, t) -> np.ndarray:
    """The follower's positions at times ``t`` (an array) if it holds the command 0 from now on
    (it does not accelerate towards the ego; never reversing: positions non-decreasing)."""
    s, v, a = (float(x) for x in follower[:3])
    pos = propagate(s, max(v, 0.0), a, 0.0, np.asarray(t, float), miqp.vehicle.tau_s)[0]
    return np.maximum.accumulate(np.maximum(pos, s))


def outruns(miqp: JointMiqp, x_ego, follower: np.ndarray, u: float) -> bool:
    """Whether the ego, holding ``u`` for a period and then u_max(v) of each period's start (the
    commit repeated), stays ``traffic.spacing_behind`` ahead of ``follower`` holding the command
    0, on a dt/8 grid over ``OUTRUN_S`` (exact flows).  The repeated commit is one feedback, so
    from the state one period later the test follows the same trajectory."""
    veh, dt = miqp.vehicle, miqp.dt
    s, v, a = (float(x) for x in x_ego[:3])
    h = dt / SUB_STEPS * np.arange(1, SUB_STEPS + 1)
    spacing = spacing_behind(miqp)
    if s - float(follower_after(miqp, follower, [0.0])[0]) < spacing:
        return False
    for k in range(int(round(OUTRUN_S / dt))):
        uk = float(u) if k == 0 else veh.u_max(max(v, 0.0))
        pos = propagate(s, v, a, uk, h, veh.tau_s)[0]
        if np.any(pos - follower_after(miqp, follower, k * dt + h) < spacing):
            return False
        s, v, a = (float(x) for x in propagate(s, v, a, uk, dt, veh.tau_s))
    return True


def commit_available(miqp: JointMiqp, s: float, v: float, a: float, l: float, r: float,
                     follower: np.ndarray | None = None, u: float | None = None) -> bool:
    """Whether the commit (``u``, default u_max(v), and lane command 1, held) clears the
    acceleration lane before the ego's front reaches its end (``JointMiqp.clear_before_end``)
    and, with a ``follower``, outruns it (:func:`outruns`)."""
    u = miqp.vehicle.u_max(v) if u is None else float(u)
    if not miqp.clear_before_end(s, v, a, l, r, 1.0, u):
        return False
    return follower is None or outruns(miqp, (s, v, a), follower, u)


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
    x1 = _after(miqp, x_ego, command)
    f1 = np.array([follower_after(miqp, follower, [miqp.dt])[0],
                   *propagate(*(float(x) for x in follower[:3]), 0.0, miqp.dt,
                              veh.tau_s)[1:]], float)
    f1[1] = max(f1[1], 0.0)
    if not committed(miqp, l, r):
        if command[1] < 0.5 or not from_plan or x1[3] >= miqp.l_clear:
            return command, ""
        path = lateral_path(veh, l, r, float(command[1]), miqp.dt / SUB_STEPS, SUB_STEPS)
        if not (path.max() > miqp.l_in or committed(miqp, x1[3], x1[4])):
            return command, ""
        if (s - float(follower[0]) > veh.length_m
                and commit_available(miqp, *x1, follower=f1)):
            return command, ""
        return ((float(command[0]), 0.0),
                f"band guard: entry refused ({float(follower[0]) - s:.1f} m to a follower that "
                f"does not absorb, no commit after the period)")
    if not commit_available(miqp, s, v, a, l, r, follower=follower):
        return command, ""
    if command[1] > 0.5 and commit_available(miqp, *x1, follower=f1):
        return command, ""
    # The commit, as fast as the target-lane leader (if any) allows (traffic.leader_cap).
    u = veh.u_max(v)
    leader = leader_ahead(x_ego, x_nv, nv_lanes, target_lane)
    if leader is not None and np.all(np.isfinite(leader)):
        u = min(u, leader_cap(miqp, x_ego, leader))
    if not commit_available(miqp, *_after(miqp, x_ego, (u, 1.0)), follower=f1):
        return command, ""
    return ((u, 1.0), f"band guard: commit held ({float(follower[0]) - s:.1f} m to a "
                      f"follower that does not absorb)")
