"""The fallback ladder as pure functions of the controller's program, the measured states and a
solve's result (no Simulator, no LeafSystem; ``AimpcController`` reads its ports, solves, asks
these rules and records what they chose).

When a step's solve gives no usable point (:func:`unusable_reason`), the ladder is:

1. ``shifted``: the previous plan shifted one step, if it is still feasible for the new state
   (:func:`shifted_plan`: its inputs re-simulated from the measured states and every
   constraint checked to 1e-6);
2. ``soft_gap`` (only with ``ego_mpc.soft_gap_fallback`` and only after a *proven infeasible*
   MIQP): the same MIQP with the gap of the next steps shrunk as little as works
   (:func:`soft_gap_spacings` gives the candidates, the controller solves them in order);
3. ``safe_stop`` (:func:`safe_command`): keep (or return to) the current lane, and
   * in the target NV's lane (l > l_in) behind the NV, or with the NV unknown: brake as hard
     as admissible without reversing;
   * in its lane ahead of it: accelerate at the admissible maximum when that clears the
     acceleration lane before its end (:func:`ahead_in_band`), else commit to the merge
     (:func:`commit_ahead`) or stop before the ramp end;
   * on the acceleration-lane side with lateral momentum that will still carry the body into
     the NV's lane (:func:`lateral_peak`): as in the lane when the gap is closing;
   * otherwise (no contact with the NV possible): the gentlest verified stop before the ramp
     end (:func:`ramp_stop_command`; the MIQP's way-out rows guarantee one exists,
     docs/safety.md).

The stopping physics these rules use is :mod:`aimpc_drake.stopping`.
"""

from __future__ import annotations

import math

import numpy as np

from .. import actuator_lag
from ..formulations.joint_miqp import JointMiqp, Plan
from ..models import lateral_path
from ..params import VehicleParams
from ..stopping import min_speed_in_period, propagate, stop_command, stopping_distance

CMD_TOL = 1e-4  # [m/s^2] admissibility tolerance when vetting a solver's first command
LATERAL_LOOKAHEAD_S = 3.0  # [s] safe stop: how far ahead lateral momentum is followed (the
                           # lateral response settles in ~3 s at omega_n = 1.091 rad/s, zeta = 1)
LATERAL_GRID_S = 0.05      # [s] grid on which the lateral peak is found
SOFT_GAP_STEPS = 3  # softened fallback: the gap may shrink in the first 3 steps (1.2 s) only
SOFT_GAP_LEVELS = (0.75, 0.5, 0.25, 0.0)  # fraction of the gap kept at step 1, tried in order


def unusable_reason(miqp: JointMiqp, x: np.ndarray, x_ego: np.ndarray) -> str:
    """Why a "successful" solver point ``x`` cannot be applied ("" if it can): a finite point
    whose first command is admissible at the measured speed and a lane command in {0, 1}."""
    if not np.isfinite(x).all():
        return "solver returned a non-finite point"
    u_a, u_l = miqp.first_command(x)
    veh = miqp.vehicle
    if not (veh.u_min_m_s2 - CMD_TOL <= u_a <= veh.u_max(float(x_ego[1])) + CMD_TOL):
        return f"solver's first command u_a = {u_a:.4g} is not admissible"
    if min(abs(u_l), abs(u_l - 1.0)) > 1e-6:
        return f"solver's lane command {u_l:.4g} is not 0 or 1"
    return ""


def shifted_plan(miqp: JointMiqp, prev: Plan | None, x_ego, x_nv) -> Plan | None:
    """Rung 1: the previous plan's inputs shifted one step and re-simulated from the measured
    states (``x_nv`` (K, 3)); returned only if every constraint of the (already updated)
    program holds to 1e-6."""
    if prev is None or not (np.all(np.isfinite(x_ego)) and np.all(np.isfinite(x_nv))):
        return None
    m, N, K = miqp, miqp.N, miqp.K
    x_nv = np.asarray(x_nv, float).reshape(K, 3)
    x = m.shifted_guess(prev)
    plan = m.unpack(x, prev.t0 + m.dt)
    xe = np.empty_like(plan.ego_states)
    xe[0] = x_ego
    for k in range(N):
        xe[k + 1] = m.models.Ad @ xe[k] + m.models.Bd @ plan.ego_inputs[k]
    xn = np.empty_like(np.asarray(plan.nv_states, float))
    un = np.asarray(plan.nv_inputs, float).reshape(K, -1)
    for i in range(K):
        xn[i, 0] = x_nv[i]
        if m.mode == "joint":
            for k in range(N):
                xn[i, k + 1] = m.models.Ad_nv @ xn[i, k] + m.models.Bd_nv[:, 0] * un[i, k]
        else:
            xn[i, 1:] = m.extrapolate(x_nv[i], m.mode)
    x[m._slices["xe"]] = xe.T.reshape(-1)
    m.set_nv_states(x, xn)
    prog = m.prog
    if not prog.CheckSatisfied(prog.GetAllConstraints(), x, 1e-6):
        return None
    return m.unpack(x, plan.t0)


def soft_gap_spacings(miqp: JointMiqp) -> list[tuple[float, np.ndarray]]:
    """Rung 2's candidates, in the order tried: for theta in ``SOFT_GAP_LEVELS`` the spacing at
    step k = 1..N is L + gap min(1, theta + (1 - theta) k / (SOFT_GAP_STEPS + 1)): a fraction
    theta of the gap is kept at the next step and the full gap is back from step 4 on.  The
    bodies never touch (spacing >= L).  After a wrong prediction the gap cannot be regained
    within a step or two, which is what makes the MIQP infeasible."""
    L, gap = miqp.vehicle.length_m, miqp.p.gap_m
    k = np.arange(1, miqp.N + 1)
    return [(theta, L + gap * np.minimum(1.0, theta + (1 - theta) * k / (SOFT_GAP_STEPS + 1)))
            for theta in SOFT_GAP_LEVELS]


def nearest_nv(x_ego: np.ndarray, x_nv: np.ndarray | None, nv_lanes, target_lane: int
               ) -> np.ndarray | None:
    """The NV the safe stop reacts to: the target-lane NV nearest to the ego along the road
    (None if any target-lane NV is unknown; the left lane is never entered).  Without a
    target-lane NV, a stand-in far behind (nothing to brake for)."""
    if x_nv is None:
        return None
    right = [i for i, lane in enumerate(nv_lanes) if lane == target_lane]
    if not right:
        return np.array([float(x_ego[0]) - 1e6, 0.0, 0.0])
    xs = np.asarray(x_nv, float)[right]
    if not np.all(np.isfinite(xs)):
        return None
    return xs[int(np.argmin(np.abs(xs[:, 0] - float(x_ego[0]))))]


def lateral_peak(vehicle: VehicleParams, l0: float, r0: float, cmd: float) -> float:
    """Largest l over the next ``LATERAL_LOOKAHEAD_S`` under a held lane command (exact lateral
    model on a ``LATERAL_GRID_S`` grid)."""
    n = int(round(LATERAL_LOOKAHEAD_S / LATERAL_GRID_S))
    return max(float(l0), float(lateral_path(vehicle, l0, r0, cmd, LATERAL_GRID_S, n).max()))


def hard_stop(vehicle: VehicleParams, dt: float, v0: float, a0: float) -> float:
    """The hardest admissible held command that never reverses (:func:`stopping.stop_command`)."""
    return float(stop_command(v0, a0, vehicle, dt))


def actuator_state(miqp: JointMiqp, x_ego) -> float:
    """The actuator's output the controller reconstructed (entry 5 of ``x_ego``, appended by
    the controller when ``ego_mpc.actuator_lag_s`` > 0); the acceleration without it."""
    return float(x_ego[5]) if len(x_ego) > 5 else float(x_ego[2])


def ramp_stop(miqp: JointMiqp, s: float, v: float, a: float, lane: float,
              hard: float, w: float | None = None) -> tuple[float, float]:
    """Stop before the ramp end, gently if a verified gentle stop exists
    (:func:`ramp_stop_command`), with the MIQP's margin if possible, else at the end itself,
    else the hard stop.  ``w``: the actuator's output (with ``miqp.actuator_lag`` > 0)."""
    for limit in (miqp.s_stop, miqp.s_end):
        u, kept = ramp_stop_command(s, v, a, limit, miqp.vehicle, miqp.dt,
                                    miqp.actuator_lag, a if w is None else w)
        if kept:
            return (u, lane)
    return (hard, lane)


def commit_ahead(miqp: JointMiqp, x_ego, s_n: float) -> tuple[float, float] | None:
    """Commit to the merge ahead of the NV: (u_max, lane command 1), if the ego's body is
    wholly ahead of the NV's (s - s_n > L) and, so held, the ego is clear of the acceleration
    lane before its front reaches the end (exact models); else None.  Holding it keeps this
    true at the next step: a smaller u (u_max falls with v) only reaches the end later, and the
    lateral motion does not depend on u."""
    s, v, a, l, r = (float(x) for x in x_ego[:5])
    u = miqp.vehicle.u_max(v)
    if s - s_n > miqp.vehicle.length_m and miqp.clear_before_end(s, v, a, l, r, 1.0, u):
        return (u, 1.0)
    return None


def ahead_in_band(miqp: JointMiqp, x_ego, lane: float, hard: float,
                  s_n: float) -> tuple[float, float]:
    """Ahead of the NV with the body in (or entering) its lane: speed away (braking would close
    the gap) -- but only if the ego is then clear of the acceleration lane before its front
    reaches the end (exact lateral model, the lane command held, the admissible maximum held),
    or if after one period of it the hard stop still ends before the end, or if committing to
    the merge (lane command 1) clears before the end; otherwise the ramp end comes first: the
    verified ramp stop (speeding away into the ramp end after a timed-out solve is what this
    rule prevents)."""
    veh = miqp.vehicle
    s, v, a, l, r = (float(x) for x in x_ego[:5])
    u = veh.u_max(v)
    if l >= miqp.l_clear and lane == 1.0:
        # Already clear of the acceleration lane: no ramp end to stop for (a hard stop here
        # would put a merged ego in front of a faster NV).
        return (u, lane)
    if miqp.clear_before_end(s, v, a, l, r, lane, u):
        return (u, lane)
    # Or: after one period at u the hard stop still ends before the end (the way out is
    # kept for the next step, which decides again).
    lam, w = miqp.actuator_lag, actuator_state(miqp, x_ego)
    if lam == 0.0:
        s1, v1, a1 = propagate(s, v, a, u, miqp.dt, veh.tau_s)
        if s1 + stopping_distance(max(float(v1), 0.0), float(a1), veh, miqp.dt) <= miqp.s_stop:
            return (u, lane)
    elif actuator_lag.stop_end(s, v, a, w, u, veh, miqp.dt, lam) <= miqp.s_stop:
        return (u, lane)
    # Or: commit to the merge ahead (lane command 1).  Returning (l < 0.5) while no stop before
    # the end is left means braking for the ramp end half in the NV's lane, in front of it.
    commit = commit_ahead(miqp, x_ego, s_n) if lane == 0.0 else None
    if commit is not None:
        return commit
    return ramp_stop(miqp, s, v, a, lane, hard, w)


def safe_command(miqp: JointMiqp, x_ego: np.ndarray, x_nv: np.ndarray | None = None
                 ) -> tuple[float, float]:
    """Rung 3, the safe stop (module docstring): ``x_nv`` is the NV it reacts to
    (:func:`nearest_nv`; None or non-finite: unknown)."""
    veh = miqp.vehicle
    if not np.all(np.isfinite(x_ego[:4])):
        # Own state unknown: brake at u_min (the safest guess while moving).
        return (veh.u_min_m_s2, float(1 if np.isfinite(x_ego[3]) and x_ego[3] > 0.5 else 0))
    s, v, a, l = (float(x) for x in x_ego[:4])
    lane = float(1 if l > 0.5 else 0)
    w = actuator_state(miqp, x_ego)
    hard = (hard_stop(veh, miqp.dt, v, a) if miqp.actuator_lag == 0.0 else
            float(actuator_lag.stop_command(v, a, w, veh, miqp.dt, miqp.actuator_lag)))
    nv_known = x_nv is not None and np.all(np.isfinite(x_nv))
    if l > miqp.l_in:
        if nv_known and s > float(x_nv[0]):
            return ahead_in_band(miqp, x_ego, lane, hard, float(x_nv[0]))
        return (hard, lane)
    # Lateral momentum: a car on the acceleration-lane side but moving left can still put its
    # body into the NV's lane before the return command takes effect.  Then, if the gap to the
    # NV is closing, act as in its lane; if the NV is pulling away, the gentle stop below.
    entering = (not math.isfinite(float(x_ego[4]))
                or lateral_peak(veh, l, float(x_ego[4]), lane) > miqp.l_in)
    if entering:
        if not nv_known:
            return (hard, lane)
        s_n, v_n = float(x_nv[0]), float(x_nv[1])
        if s <= s_n and v > v_n:   # behind and closing: brake hard
            return (hard, lane)
        if s > s_n and v_n > v:    # ahead and the NV closing from behind: speed away
            return ahead_in_band(miqp, x_ego, lane, hard, s_n)
        if s > s_n:                # ahead of a slower NV: braking would still close the gap
            commit = commit_ahead(miqp, x_ego, s_n)
            if commit is not None:
                return commit
    # Acceleration-lane side: no contact with the NV possible; stop before the ramp end.
    return ramp_stop(miqp, s, v, a, lane, hard, w)


def ramp_stop_command(s: float, v: float, a: float, s_limit: float, veh: VehicleParams,
                      dt: float, lam: float = 0.0, w: float | None = None
                      ) -> tuple[float, bool]:
    """A stop that ends at or before ``s_limit`` (the ego's centre), gentle when it can be.

    The preferred command is the constant deceleration that stops in the distance left (after
    the lag's v tau and 2 m), with a 20 % margin, never accelerating.  It is used if, after it is
    held this period, the hard stop (`stop_command` every period) from the resulting state still
    ends before ``s_limit``; otherwise the gentlest command between the hard stop and the
    preferred one that does (bisection: the end point is monotone in the command).  Returns
    (command, kept): kept is False when even the hard stop cannot end before ``s_limit`` (then
    the hard stop is returned).  If s + stopping_distance(v, a) <= s_limit (what the MIQP's
    way-out rows guarantee for the realised state), kept is True.  ``lam`` > 0: the same for a
    car with that actuator lag and actuator output ``w`` (:mod:`aimpc_drake.actuator_lag`)."""
    if lam > 0.0:
        w = a if w is None else float(w)
        hard = float(actuator_lag.stop_command(v, a, w, veh, dt, lam))

        def end(u: float) -> float:
            return float(actuator_lag.stop_end(s, v, a, w, u, veh, dt, lam))
    else:
        hard = float(stop_command(v, a, veh, dt))
        end = None
    return _ramp_stop_search(s, v, a, s_limit, veh, dt, hard, end, 30 if end is None else 12)


def _ramp_stop_search(s: float, v: float, a: float, s_limit: float, veh: VehicleParams,
                      dt: float, hard: float, end_fn, bisections: int) -> tuple[float, bool]:
    """:func:`ramp_stop_command`'s search, given the hard stop and (with a lag) the end point."""

    def end(u: float) -> float:
        if end_fn is not None:
            return end_fn(u)
        if min_speed_in_period(v, a, u, dt, veh.tau_s) < 0.0:
            return np.inf  # would reverse within the period
        s1, v1, a1 = propagate(s, v, a, u, dt, veh.tau_s)
        return float(s1 + stopping_distance(max(float(v1), 0.0), float(a1), veh, dt))

    if end(hard) > s_limit + 1e-9:
        return hard, False
    dist = s_limit - s - v * veh.tau_s - 2.0
    pref = hard if dist <= 0.5 else max(hard, min(0.0, -1.2 * v * v / (2.0 * dist)))
    if end(pref) <= s_limit:
        return float(pref), True
    lo, hi = hard, pref  # end(lo) within the limit, end(hi) not
    for _ in range(bisections):  # with a lag 12: (pref - hard) / 4096 < 2 mm/s^2
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if end(mid) <= s_limit else (lo, mid)
    return float(lo), True
