"""Stopping physics of the longitudinal model: the exact state under a held command, the exact
speed minimum inside a period, the hardest command that never reverses, the exact stopping
distance of that policy, and its linear over-estimate for the MIQP (the ramp-end "way out" rows
of :mod:`aimpc_drake.formulations.joint_miqp`, which the fallback ladder of
:mod:`aimpc_drake.policy.fallback` relies on).

Longitudinal model (paper Section II-B): s' = v, v' = a, a' = (u - a) / tau, the command u held
over each sampling period dt.  With u held from (s0, v0, a0), e(t) = 1 - exp(-t / tau):

    a(t) = u + (a0 - u) (1 - e(t)),  v(t) = v0 + u t + (a0 - u) tau e(t),
    s(t) = s0 + v0 t + u t^2 / 2 + (a0 - u) tau (t - tau e(t)).

The plant does not clamp v, so "stop" means: bring v to 0 and keep it there, never below.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.optimize import linprog

from .params import VehicleParams

STOP_MAX_STEPS = 60     # a stop from v_max at u_min takes < 8 s = 20 periods; bound the loop
ROWS_V_BREAKS = (0.0, 2.0, 5.0, 8.0, 11.0, 14.0, 17.0, 20.0, 23.0, 26.0, 30.0, 36.0)  # [m/s]
ROWS_GRID_DV = 0.25     # [m/s] grid on which the rows are fitted and checked
ROWS_GRID_DA = 0.5      # [m/s^2]


def propagate(s0, v0, a0, u, t, tau):
    """(s, v, a) at time t after (s0, v0, a0) with u held (numpy-broadcast)."""
    e = 1.0 - np.exp(-t / tau)
    a = u + (a0 - u) * (1.0 - e)
    v = v0 + u * t + (a0 - u) * tau * e
    s = s0 + v0 * t + 0.5 * u * t * t + (a0 - u) * tau * (t - tau * e)
    return s, v, a


def interior_speed_min(v0, a0, u, dt, tau: float):
    """The speed's interior minimum over (0, dt) with u held from (v0, a0) (numpy-broadcast, dt
    too), +inf where there is none: a(t) = u + (a0 - u) e^{-t/tau} = 0 only if a0 < 0 < u, at
    t* = tau ln((u - a0) / u).  (A grid of 41 points misses it by up to ~3e-5 m/s: enough for
    a stop at standstill to reverse.)"""
    v0, a0, u, dt = np.broadcast_arrays(*(np.asarray(x, float) for x in (v0, a0, u, dt)))
    out = np.full(v0.shape, np.inf)
    m = (a0 < 0.0) & (u > 0.0)
    if np.any(m):
        ts = np.full(v0.shape, np.inf)
        ts[m] = tau * np.log((u[m] - a0[m]) / u[m])
        ok = m & (ts < dt)
        tsk = np.where(ok, ts, 0.0)
        vs = v0 + u * tsk + (a0 - u) * tau * (1.0 - np.exp(-tsk / tau))
        out = np.where(ok, vs, out)
    return out if out.ndim else float(out)


def min_speed_in_period(v0, a0, u, dt, tau: float):
    """The exact smallest speed over [0, dt] with u held from (v0, a0) (numpy-broadcast, dt
    too): the ends and :func:`interior_speed_min`."""
    v0, a0, u, dt = np.broadcast_arrays(*(np.asarray(x, float) for x in (v0, a0, u, dt)))
    v_end = v0 + u * dt + (a0 - u) * tau * (1.0 - np.exp(-dt / tau))
    out = np.minimum(np.minimum(v0, v_end), interior_speed_min(v0, a0, u, dt, tau))
    return out if out.ndim else float(out)


#: The scalar stop_command's results (a pure function of its floats): the follow checks of one
#: closed loop ask for the same states many times (a follower at rest behind a stopped leader,
#: several checks of one plan).
_STOP_COMMANDS: dict[tuple, float] = {}
_STOP_COMMANDS_MAX = 16384


def stop_command(v0, a0, veh: VehicleParams, dt: float):
    """The hardest admissible held command (>= u_min, <= u_max(v0)) that keeps the speed >= 0 over
    the next period and after it (v + a tau >= 0 at the period's end: the next command can hold
    the car at rest): u_min while far from standstill, then just enough to stop at v = 0.
    Vectorised over arrays v0, a0 (v(t) is increasing in u, so bisection is exact)."""
    if (isinstance(v0, float) and isinstance(a0, float)) or (np.ndim(v0) == 0
                                                            and np.ndim(a0) == 0):
        v0, a0, dt = float(v0), float(a0), float(dt)
        if not (math.isfinite(v0) and math.isfinite(a0)):
            return _stop_command_scalar(v0, a0, veh, dt)
        # Keyed on every number the command depends on.  0.0 and -0.0 share a key: they give
        # the same command (v0 and a0 enter only sums with non-zero terms and comparisons).
        key = (v0, a0, dt, veh.tau_s, veh.u_min_m_s2, veh.m1_1_s, veh.b1_m_s2, veh.m2_1_s,
               veh.b2_m_s2)
        got = _STOP_COMMANDS.get(key)
        if got is None:
            got = _stop_command_scalar(v0, a0, veh, dt)
            if len(_STOP_COMMANDS) >= _STOP_COMMANDS_MAX:
                _STOP_COMMANDS.clear()
            _STOP_COMMANDS[key] = got
        return got
    v0 = np.asarray(v0, float)
    a0 = np.asarray(a0, float)
    tau = veh.tau_s
    ed = np.exp(-dt / tau)

    def vmin(u, v0, a0):
        v_end = v0 + u * dt + (a0 - u) * tau * (1.0 - ed)
        a_dt = u + (a0 - u) * ed
        return np.minimum(min_speed_in_period(v0, a0, u, dt, tau), v_end + a_dt * tau)

    lo = np.full(v0.shape, veh.u_min_m_s2)
    hi = np.maximum(veh.u_min_m_s2, np.minimum(veh.m1_1_s * np.maximum(v0, 0) + veh.b1_m_s2,
                                               veh.m2_1_s * np.maximum(v0, 0) + veh.b2_m_s2))
    out = lo.copy()
    need = vmin(lo, v0, a0) < 0.0  # u_min would reverse: bisect on these only
    if np.any(need):
        vn, an, a, b = v0[need], a0[need], lo[need], hi[need]
        bad_hi = vmin(b, vn, an) < 0.0
        for _ in range(30):
            mid = 0.5 * (a + b)
            good = vmin(mid, vn, an) >= 0.0
            b = np.where(good, mid, b)
            a = np.where(good, a, mid)
        out[need] = np.where(bad_hi, hi[need], b)
    return out if out.ndim else float(out)


def _stop_command_scalar(v0: float, a0: float, veh: VehicleParams, dt: float) -> float:
    """`stop_command` for one state in plain floats: the same operations in the same order
    (``np.exp`` / ``np.log`` as in the array form), so the same command to the last digit
    without the array overhead of thirty bisection steps."""
    if not (math.isfinite(v0) and math.isfinite(a0)):
        return float(stop_command(np.array([v0]), np.array([a0]), veh, dt)[0])
    tau = veh.tau_s
    ed = float(np.exp(-dt / tau))
    one_ed = 1.0 - ed
    braking = a0 < 0.0   # an interior speed minimum needs a0 < 0 < u

    def keeps(u):
        """vmin(u) >= 0 of the array form: every term of its minimum >= 0."""
        if v0 < 0.0:
            return False
        v_end = v0 + u * dt + (a0 - u) * tau * one_ed
        if v_end < 0.0 or v_end + (u + (a0 - u) * ed) * tau < 0.0:
            return False
        if braking and u > 0.0:   # interior_speed_min
            ts = tau * float(np.log((u - a0) / u))
            if ts < dt and v0 + u * ts + (a0 - u) * tau * (1.0 - float(np.exp(-ts / tau))) < 0.0:
                return False
        return True

    lo = veh.u_min_m_s2
    vp = max(v0, 0.0)
    hi = max(lo, min(veh.m1_1_s * vp + veh.b1_m_s2, veh.m2_1_s * vp + veh.b2_m_s2))
    if keeps(lo):
        return float(lo)
    if not keeps(hi):
        return float(hi)
    a, b = lo, hi
    for _ in range(30):
        mid = 0.5 * (a + b)
        if keeps(mid):
            b = mid
        else:
            a = mid
    return float(b)


def stopping_distance(v0, a0, veh: VehicleParams, dt: float):
    """Distance travelled until standstill under `stop_command` applied every period (exact
    model), from speed v0 >= 0 and acceleration a0 (vectorised)."""
    v = np.array(v0, float, ndmin=1)
    a = np.array(a0, float, ndmin=1)
    s = np.zeros_like(v)
    for _ in range(STOP_MAX_STEPS):
        moving = v > 1e-6  # at rest (the last command left v + a tau >= 0, a -> 0)
        if not np.any(moving):
            break
        u = np.asarray(stop_command(v, a, veh, dt))
        s2, v2, a2 = propagate(s, v, a, u, dt, veh.tau_s)
        s, v, a = (np.where(moving, s2, s), np.where(moving, v2, v), np.where(moving, a2, a))
    return s if np.ndim(v0) else float(s[0])


@lru_cache(maxsize=16)
def stop_rows(veh: VehicleParams, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Planes (c_v, c_a, f), one per speed segment of ``ROWS_V_BREAKS``, whose maximum
    over-estimates `stopping_distance` on v in [0, v_max], a in [u_min, max(b1, b2)]:

        D(v, a) <= max_i (c_v[i] v + c_a[i] a + f[i]),

    so the MIQP rows  s + c_v[i] v + c_a[i] a + f[i] <= s_end  (all i) imply that the safe stop
    from (s, v, a) ends before s_end.  D is non-decreasing in v and in a, so on a grid cell
    [v_j, v_j+1] x [a_m, a_m+1] it is at most D(v_j+1, a_m+1); a plane with c_v, c_a >= 0 is at
    least its value at (v_j, a_m) there.  Each segment's plane is the LP-tightest one with
    plane(v_j, a_m) >= D(v_j+1, a_m+1) on every cell of the segment: a bound that holds on the
    whole box, not only on the grid (for the running maximum of D, which is >= D).  Returns (C (K, 2), f (K,), slack), slack the largest
    over-estimate at the grid points [m] (the rows' conservatism)."""
    vmax = veh.v_max_m_s
    a_hi = max(veh.b1_m_s2, veh.b2_m_s2)
    vg = np.linspace(0.0, vmax, int(round(vmax / ROWS_GRID_DV)) + 1)
    ag = np.linspace(veh.u_min_m_s2, a_hi, int(np.ceil((a_hi - veh.u_min_m_s2) / ROWS_GRID_DA)) + 1)
    V, A = np.meshgrid(vg, ag, indexing="ij")
    D = stopping_distance(V.ravel(), A.ravel(), veh, dt).reshape(V.shape)
    # D is non-decreasing in v and a except near standstill with a < 0 (v + a tau < 0: a car
    # that reverses whatever it does, < 1 m); the running maximum over both axes is a monotone
    # upper bound of D, and the planes bound that.
    D = np.maximum.accumulate(np.maximum.accumulate(D, axis=0), axis=1)
    breaks = [b for b in ROWS_V_BREAKS if b < vmax] + [vmax]
    C, f = [], []
    Vc, Ac, Dc = V[:-1, :-1], A[:-1, :-1], D[1:, 1:]  # cell corners and cell maxima
    for v_lo, v_hi in zip(breaks[:-1], breaks[1:]):
        m = (Vc >= v_lo - 1e-9) & (Vc < v_hi - 1e-9)
        pv, pa, pd = Vc[m], Ac[m], Dc[m]
        res = linprog(c=[pv.sum(), pa.sum(), float(pv.size)],
                      A_ub=-np.column_stack([pv, pa, np.ones_like(pv)]), b_ub=-pd,
                      bounds=[(0, None), (0, None), (None, None)], method="highs")
        if res.status != 0:
            raise RuntimeError(f"stop_rows: LP failed on [{v_lo}, {v_hi}] m/s: {res.message}")
        C.append(res.x[:2])
        f.append(res.x[2])
    C, f = np.array(C), np.array(f)
    plane = (C[:, 0][:, None] * V.ravel() + C[:, 1][:, None] * A.ravel() + f[:, None]).max(0)
    if not np.all(plane >= D.ravel() - 1e-9):
        raise RuntimeError("stop_rows: the planes do not cover the stopping distance")
    C.setflags(write=False)  # shared by the lru_cache: a pure cache only if nobody mutates it
    f.setflags(write=False)
    return C, f, float((plane - D.ravel()).max())
