"""Stopping physics for an ego whose acceleration command passes through a first-order actuator
lag the MPC's model does not have (``ego_mpc.actuator_lag_s`` = lam, the lag the controller
assumes; docs/safety.md, section 1b).

Plant (``sim.ego_actuator_lag_s``): s' = v, v' = a, a' = (w - a) / tau, w' = (u - w) / lam, the
command u held over each sampling period; w, the actuator's output, is a hidden state the
controller reconstructs from its own commands (:func:`next_actuator`).  With u held from
(s0, v0, a0, w0), dw = w0 - u, da = a0 - u and lam != tau:

    w(t) = u + dw exp(-t/lam),
    a(t) = u + da exp(-t/tau) + dw k(t),          k(t) = lam / (lam - tau) (exp(-t/lam) - exp(-t/tau)),
    v(t) = v0 + u t + da tau (1 - exp(-t/tau)) + dw K1(t),       K1 = integral of k,
    s(t) = s0 + v0 t + u t^2/2 + da tau (t - tau (1 - exp(-t/tau))) + dw K2(t),  K2 = integral of K1,

and the double-root forms for lam = tau.  Every function here is exact for this plant; at lam = 0
each one *is* the lag-free function of :mod:`aimpc_drake.stopping` (the same call), so a
controller that assumes no lag computes what it computes without this module.

The stop policy (:func:`stop_command`) is the hardest admissible held command that keeps v >= 0
over the period and over the continuation with u = 0 from the period's end (the lag-free rule's
"v + a tau >= 0", which is that continuation for lam = 0).  u = 0 then keeps v >= 0 at the next
period, so the policy never reverses once it has started; every speed here is increasing in u (a
cascade of first-order lags and an integrator has a non-negative impulse response), so
bisection on u is exact.
"""

from __future__ import annotations

import math

import numpy as np

from . import stopping
from .params import VehicleParams

DEGENERATE_S = 1e-9   # [s] |lam - tau| below this: the double-root forms (cancellation < 1e-7)
ROOT_BISECTIONS = 20  # speed minimum inside a period: root of a(t) to dt / 2^20 (v error < 1e-9)
CMD_BISECTIONS = 24   # stop command: u to (u_max - u_min) / 2^24, on the non-reversing side
FIRST_GRID = 15       # first-command bound of the way-out rows: coarse then fine grid on u
REST_M_S = 1e-3      # [m/s] the stop counts as ended below this speed, and its rest as REST_TAIL_M
REST_TAIL_M = 0.01   # [m] the rest of a stop below REST_M_S: the policy then holds u ~ 0 and
                     # the speed decays by ~0.4 per period (a stop from 20 m/s: < 1 mm left)


def _kernels(t, tau: float, lam: float):
    """k, K1, K2 of the module docstring at times t (numpy)."""
    t = np.asarray(t, float)
    et = np.exp(-t / tau)
    if abs(lam - tau) < DEGENERATE_S:
        k = t / tau * et
        K1 = tau * (1.0 - et * (1.0 + t / tau))
        K2 = tau * t - 2.0 * tau * tau + tau * tau * et * (2.0 + t / tau)
        return k, K1, K2
    el = np.exp(-t / lam)
    c = lam / (lam - tau)
    k = c * (el - et)
    K1 = c * (lam * (1.0 - el) - tau * (1.0 - et))
    K2 = c * (lam * (t - lam * (1.0 - el)) - tau * (t - tau * (1.0 - et)))
    return k, K1, K2


def propagate(s0, v0, a0, w0, u, t, tau: float, lam: float):
    """(s, v, a, w) at time t after (s0, v0, a0, w0) with u held (numpy-broadcast)."""
    if lam == 0.0:
        s, v, a = stopping.propagate(s0, v0, a0, u, t, tau)
        return s, v, a, np.asarray(u, float) + 0.0 * np.asarray(t, float)
    t = np.asarray(t, float)
    dw = np.asarray(w0, float) - u
    da = np.asarray(a0, float) - u
    k, K1, K2 = _kernels(t, tau, lam)
    et = np.exp(-t / tau)
    w = u + dw * np.exp(-t / lam)
    a = u + da * et + dw * k
    v = v0 + u * t + da * tau * (1.0 - et) + dw * K1
    s = s0 + v0 * t + 0.5 * u * t * t + da * tau * (t - tau * (1.0 - et)) + dw * K2
    return s, v, a, w


def next_actuator(w0, u, dt: float, lam: float):
    """The actuator's output after u is held for dt from w0: the controller's estimate of the
    hidden state, exact when the plant's lag is ``lam`` and it receives the command."""
    if lam == 0.0:
        return u
    return u + (w0 - u) * math.exp(-dt / lam)


def _accel(t, a0, w0, u, tau: float, lam: float):
    k, _, _ = _kernels(t, tau, lam)
    return u + (a0 - u) * np.exp(-t / tau) + (w0 - u) * k


def _stationary_time(a0, w0, u, tau: float, lam: float):
    """The time where a'(t) = 0 (a is monotone on either side; at most one such time), +inf
    where there is none."""
    a0, w0, u = np.broadcast_arrays(*(np.asarray(x, float) for x in (a0, w0, u)))
    dw, da = w0 - u, a0 - u
    out = np.full(a0.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if abs(lam - tau) < DEGENERATE_S:
            # a - u = (da + dw t / tau) exp(-t / tau): a' = 0 at t = tau (1 - da / dw)
            t = tau * (1.0 - da / dw)
        else:
            beta = dw * lam / (lam - tau)   # coefficient of exp(-t/lam)
            alpha = da - beta               # coefficient of exp(-t/tau)
            # a' = -alpha/tau e^{-t/tau} - beta/lam e^{-t/lam} = 0
            r = -beta * tau / (alpha * lam)
            t = np.log(r) / (1.0 / lam - 1.0 / tau)
        ok = np.isfinite(t) & (t > 0.0)
    out[ok] = t[ok]
    return out


def min_speed(v0, a0, w0, u, T, tau: float, lam: float):
    """The exact smallest speed over [0, T] with u held from (v0, a0, w0) (numpy-broadcast):
    the ends and every upward zero crossing of a(t) (a is monotone between 0, the time of its
    stationary point and T, so each piece has at most one, found by bisection)."""
    v0, a0, w0, u, T = np.broadcast_arrays(*(np.asarray(x, float) for x in (v0, a0, w0, u, T)))
    speed = lambda t: propagate(0.0, v0, a0, w0, u, t, tau, lam)[1]
    out = np.minimum(v0, speed(T))
    td = np.minimum(_stationary_time(a0, w0, u, tau, lam), T)
    for lo, hi in ((np.zeros_like(T), td), (td, T)):
        alo, ahi = _accel(lo, a0, w0, u, tau, lam), _accel(hi, a0, w0, u, tau, lam)
        m = (alo < 0.0) & (ahi > 0.0) & (hi > lo)
        if not np.any(m):
            continue
        a_, b_ = lo.copy(), hi.copy()
        for _ in range(ROOT_BISECTIONS):
            mid = 0.5 * (a_ + b_)
            neg = _accel(mid, a0, w0, u, tau, lam) < 0.0
            a_, b_ = np.where(neg, mid, a_), np.where(neg, b_, mid)
        # v is smallest at the crossing; the bracket's ends bound it from above, and v is
        # stationary there, so the left end (a < 0 up to it) is within |a'| h^2 of the minimum.
        vm = np.minimum(speed(a_), speed(b_))
        out = np.where(m, np.minimum(out, vm), out)
    return out


def continuation_min_speed(v0, a0, w0, tau: float, lam: float):
    """The exact smallest speed over [0, inf) with u = 0 from (v0, a0, w0) (numpy): a(t) =
    alpha exp(-t/tau) + beta exp(-t/lam) has at most one zero, in closed form; the limit speed
    is v0 + a0 tau + w0 lam."""
    v0, a0, w0 = np.broadcast_arrays(*(np.asarray(x, float) for x in (v0, a0, w0)))
    out = np.minimum(v0, v0 + a0 * tau + w0 * lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        if abs(lam - tau) < DEGENERATE_S:
            t = -a0 * tau / w0
        else:
            beta = w0 * lam / (lam - tau)
            alpha = a0 - beta
            t = np.log(-beta / alpha) / (1.0 / lam - 1.0 / tau)
    t = np.where(np.isfinite(t) & (t > 0.0), t, 0.0)
    vt = propagate(0.0, v0, a0, w0, 0.0, t, tau, lam)[1]
    return np.minimum(out, vt)


def keeps(v0, a0, w0, u, dt: float, tau: float, lam: float):
    """Whether u held for dt keeps v >= 0 over the period and over the u = 0 continuation from
    its end (numpy-broadcast)."""
    _, v1, a1, w1 = propagate(0.0, v0, a0, w0, u, dt, tau, lam)
    return ((min_speed(v0, a0, w0, u, dt, tau, lam) >= 0.0)
            & (continuation_min_speed(v1, a1, w1, tau, lam) >= 0.0))


def stop_command(v0, a0, w0, veh: VehicleParams, dt: float, lam: float):
    """The hardest admissible held command (>= u_min, <= u_max(v0)) that keeps v >= 0 over the
    period and after it (module docstring): u_min while far from standstill.  At lam = 0:
    :func:`stopping.stop_command`.  Vectorised over arrays."""
    if lam == 0.0:
        return stopping.stop_command(v0, a0, veh, dt)
    scalar = np.ndim(v0) == 0 and np.ndim(a0) == 0 and np.ndim(w0) == 0
    v0, a0, w0 = np.broadcast_arrays(*(np.array(x, float, ndmin=1) for x in (v0, a0, w0)))
    tau = veh.tau_s
    vp = np.maximum(v0, 0.0)
    lo = np.full(v0.shape, veh.u_min_m_s2)
    hi = np.maximum(lo, np.minimum(veh.m1_1_s * vp + veh.b1_m_s2, veh.m2_1_s * vp + veh.b2_m_s2))
    out = lo.copy()
    need = ~keeps(v0, a0, w0, lo, dt, tau, lam)
    if np.any(need):
        vn, an, wn, a, b = v0[need], a0[need], w0[need], lo[need], hi[need]
        bad_hi = ~keeps(vn, an, wn, b, dt, tau, lam)
        for _ in range(CMD_BISECTIONS):
            mid = 0.5 * (a + b)
            good = keeps(vn, an, wn, mid, dt, tau, lam)
            b = np.where(good, mid, b)
            a = np.where(good, a, mid)
        out[need] = np.where(bad_hi, hi[need], b)
    return float(out[0]) if scalar else out


def no_reverse(v0: float, a0: float, w0: float, u: float, veh: VehicleParams, dt: float,
               lam: float) -> float:
    """``u`` if held it keeps v >= 0 over the period and after it (:func:`keeps`); else the
    smallest command that does, :func:`stop_command` (every smaller one reverses: the speeds
    are increasing in u).  The lagged car's standstill: a command chosen for the model that
    would roll it backwards is raised just enough."""
    if v0 < 0.0 or bool(keeps(v0, a0, w0, u, dt, veh.tau_s, lam)):
        return float(u)
    return max(float(u), float(stop_command(v0, a0, w0, veh, dt, lam)))


def stopping_distance(v0, a0, w0, veh: VehicleParams, dt: float, lam: float):
    """Distance travelled until standstill under :func:`stop_command` applied every period
    (exact lagged plant; the rest below ``REST_M_S`` counted as ``REST_TAIL_M``), from
    v0 >= 0, a0, w0 (vectorised).  At lam = 0:
    :func:`stopping.stopping_distance`."""
    if lam == 0.0:
        return stopping.stopping_distance(v0, a0, veh, dt)
    scalar = np.ndim(v0) == 0 and np.ndim(a0) == 0 and np.ndim(w0) == 0
    v, a, w = (np.array(x, float, ndmin=1) for x in np.broadcast_arrays(v0, a0, w0))
    s = np.zeros_like(v)
    for _ in range(stopping.STOP_MAX_STEPS):
        moving = v > REST_M_S
        if not np.any(moving):
            break
        u = np.asarray(stop_command(v, a, w, veh, dt, lam))
        s2, v2, a2, w2 = propagate(s, v, a, w, u, dt, veh.tau_s, lam)
        s, v, a, w = (np.where(moving, x2, x) for x2, x in ((s2, s), (v2, v), (a2, a), (w2, w)))
    s = s + np.where(v > 0.0, REST_TAIL_M, 0.0)
    return float(s[0]) if scalar else s


def stop_end(s, v, a, w, u, veh: VehicleParams, dt: float, lam: float):
    """Where the car stops if u is held this period and :func:`stop_command` is applied after
    it, at most: s(dt) + :func:`stopping_distance_bound` (vectorised over u; +inf where u reverses
    within the period)."""
    u = np.asarray(u, float)
    s1, v1, a1, w1 = propagate(s, v, a, w, u, dt, veh.tau_s, lam)
    end = s1 + stopping_distance(np.maximum(v1, 0.0), a1, w1, veh, dt, lam)
    rev = min_speed(v, a, w, u, dt, veh.tau_s, lam) < 0.0
    return np.where(rev, np.inf, end)


def first_command_bound(s, v, a, w, s_limit: float, veh: VehicleParams, dt: float,
                        lam: float) -> float:
    """The largest first command u0 (on a grid, from below) after which the lagged car's stop
    still ends at or before ``s_limit``: the end point s(dt) + D(x(dt)) is non-decreasing in u0,
    so every u0 <= this keeps it.  u_max(v) if the admissible maximum keeps it; -inf if no
    admissible command does.  (Reversing inside the period is the no-reversing rows' and
    :func:`stop_command`'s concern, not this bound's.)"""
    u_lo, u_hi = veh.u_min_m_s2, max(veh.u_min_m_s2, veh.u_max(max(v, 0.0)))

    def ok(u):
        s1, v1, a1, w1 = propagate(s, v, a, w, np.asarray(u, float), dt, veh.tau_s, lam)
        return s1 + stopping_distance(np.maximum(v1, 0.0), a1, w1, veh, dt, lam) <= s_limit

    if bool(ok(np.array([u_hi]))[0]):
        return u_hi
    lo, hi = u_lo, u_hi
    for level in range(2):
        g = np.linspace(lo, hi, FIRST_GRID)
        good = np.flatnonzero(ok(g))
        if good.size == 0:
            return -math.inf if level == 0 else lo
        j = int(good[-1])
        if j == len(g) - 1:
            return float(g[j])
        lo, hi = float(g[j]), float(g[j + 1])
    return lo

