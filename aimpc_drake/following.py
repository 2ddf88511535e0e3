"""Following a leader in its lane without ever hitting it: the Responsibility-Sensitive-Safety
longitudinal condition for cars with the first-order lag, as pure functions.

Both cars have the model of :mod:`aimpc_drake.stopping` (s' = v, v' = a,
a' = (u - a) / tau, u held over each period dt, u >= u_min).  The follower is *safe* behind its
leader when it can still stop behind it if the leader brakes at its limit from now on:

    S_f(t) <= S_l(t) - spacing      for all t >= 0,                                   (I)

with S_f the follower's positions under the safe stop (`stopping.stop_command` every period,
never reversing) and S_l the leader's lowest possible positions: u = u_lead (its hardest
braking, the vehicle's u_min by default) held, at rest once its speed reaches 0 (a leader never
reverses).  Any leader whose commands are >= u_lead is at or ahead of S_l at every time (its
speed is increasing in its command history), so (I) does not depend on what the leader does.

(I) is kept by induction: if it holds now and the follower applies the safe stop, it holds at the
next sample, because the safe stop from the next state is the same trajectory one period later
and the leader's lowest positions from its next state are at or above today's.  So the follower
may apply any plan whose next state satisfies (I) against today's leader state one period later
(:func:`follow_margin` with ``delay = dt``), and the safe stop otherwise.

(I) is evaluated on a grid of ``dt / SUB`` (the exact flow at every grid point); between two
grid points the gap is within A h^2 / 8 of its linear interpolation (A the largest relative
acceleration, h the grid step), which the margin subtracts.
"""

from __future__ import annotations

import math

import numpy as np

from .params import VehicleParams
from .stopping import STOP_MAX_STEPS, propagate, stop_command

SUB = 8  # grid points per period on which (I) is checked


#: lead_stop_time's results per (v0, a0, u, tau): a pure function of its floats, asked for the
#: same leader state by the follow rows and the follow check of one NV solve.
_STOP_TIMES: dict[tuple[float, float, float, float], float] = {}
_STOP_TIMES_MAX = 4096


def lead_stop_time(v0: float, a0: float, u: float, tau: float) -> float:
    """First time at which the speed under u < 0 held from (v0, a0) reaches 0 [s] (0 if it
    is already at rest and not accelerating)."""
    key = (max(float(v0), 0.0), float(a0), float(u), float(tau))
    got = _STOP_TIMES.get(key)
    if got is None:
        got = _lead_stop_time(*key)
        if len(_STOP_TIMES) >= _STOP_TIMES_MAX:
            _STOP_TIMES.clear()
        _STOP_TIMES[key] = got
    return got


def _lead_stop_time(v0: float, a0: float, u: float, tau: float) -> float:
    if v0 <= 0.0 and a0 <= 0.0:
        return 0.0
    # v(t) = v0 + u t + (a0 - u) tau (1 - e^{-t/tau}) <= v0 + max(a0 - u, 0) tau + u t
    hi = (v0 + max(a0 - u, 0.0) * tau) / -u + 1e-9
    lo = 0.0 if v0 > 0.0 else 1e-12
    for _ in range(60):  # v > 0 on (0, root), < 0 after it (v is concave or decreasing)
        mid = 0.5 * (lo + hi)
        v = v0 + u * mid + (a0 - u) * tau * (1.0 - np.exp(-mid / tau))
        new = (mid, hi) if v > 0.0 else (lo, mid)
        if new == (lo, hi):   # a step is a function of (lo, hi): every later one is this one
            break
        lo, hi = new
    return hi


def lead_lowest_positions(x_lead, times, veh: VehicleParams, u_lead: float | None = None):
    """The leader's lowest possible positions at ``times`` [s] (>= 0) from its state
    [s, v, a]: ``u_lead`` (default ``veh.u_min_m_s2``) held, at rest from its stop on."""
    u = veh.u_min_m_s2 if u_lead is None else float(u_lead)
    s0, v0, a0 = (float(x) for x in x_lead)
    t_stop = lead_stop_time(v0, a0, u, veh.tau_s)
    t = np.minimum(np.asarray(times, float), t_stop)
    return propagate(s0, max(v0, 0.0), a0, u, t, veh.tau_s)[0]


def stop_positions(x, veh: VehicleParams, dt: float, n_periods: int = STOP_MAX_STEPS):
    """The follower's positions under the safe stop from [s, v, a] on the grid t = j dt / SUB,
    j = 0..SUB n_periods (shape (SUB n_periods + 1,))."""
    s, v, a = (float(z) for z in x)
    h = dt / SUB
    sub = h * np.arange(1, SUB + 1)
    tau = veh.tau_s
    # Each period's start state and command in floats (the period's end is `propagate` at
    # t = sub[-1], the same operations on the same numbers), then every period's grid in one
    # `propagate` over (periods, SUB): the same values as period by period.
    e_sub = 1.0 - np.exp(-sub / tau)
    t_end, e_end = float(sub[-1]), float(e_sub[-1])
    starts, rest = [], None
    u_min, e = veh.u_min_m_s2, math.exp(-dt / tau)
    for _ in range(n_periods):
        if v <= 1e-6:  # at rest, as in `stopping.stopping_distance`
            rest = s
            break
        u = u_min
        v_end = v + u * dt + (a - u) * tau * (1.0 - e)
        if min(v_end, v_end + (u + (a - u) * e) * tau) < 0.0:  # near standstill
            u = float(stop_command(v, a, veh, dt))
        starts.append((s, v, a, u))
        s, v, a = (s + v * t_end + 0.5 * u * t_end * t_end
                   + (a - u) * tau * (t_end - tau * e_end),
                   v + u * t_end + (a - u) * tau * e_end,
                   u + (a - u) * (1.0 - e_end))
    out = [np.array([float(x[0])])]
    if starts:
        st = np.array(starts)   # (periods, 4): columns s, v, a, u
        s0, v0, a0, u0 = (st[:, j:j + 1] for j in range(4))
        out.append(propagate(s0, v0, a0, u0, sub, tau)[0].reshape(-1))
    if rest is not None:
        out.append(np.full(SUB * (n_periods - len(starts)), rest))
    return np.concatenate(out)[: SUB * n_periods + 1]


#: follow_margin's results per exact arguments (the vehicle by identity, kept alive by the
#: entry): a pure function, asked again for the same states by the closed loops of one sweep
#: (the same follower behind the same leader under every method, a platoon at rest).
_MARGINS: dict[tuple, tuple[VehicleParams, float]] = {}
_MARGINS_MAX = 16384


def follow_margin(x_follower, x_lead, veh: VehicleParams, dt: float, spacing: float, *,
                  delay: float = 0.0, u_lead: float | None = None) -> float:
    """How far the follower stays behind the spacing in (I) [m], at worst: >= 0 means safe.

    ``x_follower`` is the follower's state ``delay`` seconds after the time of ``x_lead``
    (``delay = dt``: a planned next state checked against the leader observed now)."""
    u = veh.u_min_m_s2 if u_lead is None else float(u_lead)
    key = (*(float(z) for z in x_follower), *(float(z) for z in x_lead), id(veh), float(dt),
           float(spacing), float(delay), u)
    got = _MARGINS.get(key)
    if got is not None and got[0] is veh:   # `is`: the id is not one of a collected object
        return got[1]
    margin = _follow_margin(x_follower, x_lead, veh, dt, spacing, delay, u)
    if len(_MARGINS) >= _MARGINS_MAX:
        _MARGINS.clear()
    _MARGINS[key] = (veh, margin)
    return margin


def _follow_margin(x_follower, x_lead, veh: VehicleParams, dt: float, spacing: float,
                   delay: float, u: float) -> float:
    # STOP_MAX_STEPS periods (24 s at dt = 0.4 s) outlast any stop from v_max: at the grid's
    # end both cars are at rest, and the gap no longer changes.
    sf = stop_positions(x_follower, veh, dt, STOP_MAX_STEPS)
    t = delay + (dt / SUB) * np.arange(sf.size)
    sl = lead_lowest_positions(x_lead, t, veh, u)
    a_hi = max(veh.b1_m_s2, veh.b2_m_s2)
    interp = (a_hi - min(veh.u_min_m_s2, u)) * (dt / SUB) ** 2 / 8.0
    return float(np.min(sl - sf) - spacing - interp)


def admissible_start(gap_m: float, v_follower: float, v_lead: float, veh: VehicleParams,
                     dt: float, spacing: float) -> bool:
    """(I) at the start of a run: the follower ``gap_m`` (centre to centre) behind its leader,
    both at a = 0, can stop behind it with ``spacing`` if the leader brakes at u_min now."""
    return follow_margin((0.0, v_follower, 0.0), (gap_m, v_lead, 0.0), veh, dt, spacing) >= 0.0
