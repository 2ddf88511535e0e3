"""Entry rows of the joint MIQP: the ego's body enters the target lane's band in front of an NV
only where that NV can stop behind it if the ego brakes at its limit from then on
(docs/safety.md, section 6, "The entry: rows (E)").

Both cars have the model of :mod:`aimpc_drake.stopping` (s' = v, v' = a, a' = (u - a) / tau,
u held).  The body enters the band during period p (from t_p to t_p+1: the first period of a
run of the plan's lane sequence on which l > l_in at a sample or sub-step).  The NV behind is
assumed to keep at most ``u_resp = u_max(0)`` (an upper bound of u_max(v) for v >= 0) for
``response_s`` (``ego_mpc.entry_response_s``, one period: the response time of
:func:`aimpc_drake.policy.traffic.follower_absorbs`) and then to brake at u_min; the ego's
lowest positions from t_p are those of u_min held.  With the exact linear flow and no clamp at
rest both are affine in the states at t_p:

    S_f(t_p + t) <= F(t) . x_n(p) + f(t)        (until the NV's speed reaches 0),
    S_e(t_p + t) >= E(min(t, T_e)) . x_e(p) + e(min(t, T_e))   (every t >= 0),

the second because positions never decrease (the ego's commands are >= u_min, it never
reverses) and T_e is any grid time (the ego's stop time from its current state, rounded to the
grid).  The rows ask, on the grid t_j = j dt up to the first grid time past the NV's stop,

    E_j . x_e(p) + e_j - F_j . x_n(p) - f_j >= L + 2 A dt^2 / 8,                         (E)

A = max(b1, b2) - u_min, the largest relative acceleration.  Between grid points the gap is
within A dt^2 / 8 of its interpolation, so (E) keeps the NV behind the ego's lowest positions
with the spacing L + A dt^2 / 8 of :func:`aimpc_drake.policy.traffic.spacing_behind` at every
instant (after its stop the real NV stands still while the rows' position would reverse; the row
past its stop covers the rest).

This module holds the coefficients; the rows are built by
:class:`~aimpc_drake.formulations.joint_miqp.JointMiqp` and mirrored in the structured searches
(:mod:`aimpc_drake.solvers.merge_bnb`, :mod:`aimpc_drake.solvers.contingency_bnb`).
"""

from __future__ import annotations

import math

import numpy as np

from ..following import lead_stop_time
from ..params import VehicleParams
from ..stopping import propagate


def lin_positions(times, phases, u_final: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions at ``times`` [s] under held commands, as affine maps of the initial state:
    ``(C, c0)`` with s(t) = C @ [s0, v0, a0] + c0, shapes (n, 3) and (n,).  ``phases``: a list of
    (duration [s], command) applied first, ``u_final`` after them; exact flow, no clamp."""
    times = np.asarray(times, float)

    def pos(x0, with_u):
        out = np.empty(times.size)
        for n, t in enumerate(times):
            s, v, a = x0
            left = float(t)
            for dur, u in phases:
                h = min(dur, left)
                s, v, a = propagate(s, v, a, u if with_u else 0.0, h, tau)
                left -= h
            s, v, a = propagate(s, v, a, u_final if with_u else 0.0, left, tau)
            out[n] = s
        return out

    c0 = pos((0.0, 0.0, 0.0), True)
    C = np.stack([pos(e, False) for e in np.eye(3)], axis=1)
    return C, c0


class EntryRows:
    """The coefficients of the rows (E) for one vehicle and period (module docstring)."""

    def __init__(self, vehicle: VehicleParams, dt: float, response_s: float):
        veh = self.vehicle = vehicle
        self.dt = dt
        self.response_s = float(response_s)
        self.tau = veh.tau_s
        self.u_resp = veh.u_max(0.0)
        self.a_rel = max(veh.b1_m_s2, veh.b2_m_s2) - veh.u_min_m_s2
        #: Centre-to-centre spacing kept at every instant [m] (traffic.spacing_behind).
        self.spacing = veh.length_m + self.a_rel * dt * dt / 8.0
        #: What each grid row asks [m]: the spacing plus the between-grid bound.
        self.margin = self.spacing + self.a_rel * dt * dt / 8.0
        # Grid: from the entry sample to past the stop of the fastest NV (v_max, a_hi).
        self.n_grid = self.grid_size(veh.v_max_m_s, max(veh.b1_m_s2, veh.b2_m_s2))
        t = dt * np.arange(self.n_grid)
        self.times = t
        #: The NV from its state at t_p: u_resp for response_s, then u_min; at t_p + t_j.
        self.F, self.f0 = lin_positions(t, [(self.response_s, self.u_resp)],
                                        veh.u_min_m_s2, self.tau)
        self._ego = {}

    def nv_stop_time(self, v_hi: float, a_hi: float) -> float:
        """Upper bound of the time from t_p to the NV's stop under the assumed response [s],
        from upper bounds of its speed and acceleration at t_p."""
        r = self.response_s
        _, v1, a1 = propagate(0.0, max(v_hi, 0.0), a_hi, self.u_resp, r, self.tau)
        return r + lead_stop_time(float(v1), float(a1), self.vehicle.u_min_m_s2, self.tau)

    def grid_size(self, v_hi: float, a_hi: float) -> int:
        """Rows needed on the grid: up to the first grid time at or past the NV's stop."""
        return int(math.ceil(self.nv_stop_time(v_hi, a_hi) / self.dt - 1e-9)) + 1

    def ego_stop_grid(self, v: float, a: float) -> float:
        """T_e: the ego's stop time under u_min from (v, a), rounded to the grid [s]."""
        t = lead_stop_time(max(v, 0.0), a, self.vehicle.u_min_m_s2, self.tau)
        return self.dt * min(round(t / self.dt), self.n_grid - 1)

    def ego(self, t_e: float) -> tuple[np.ndarray, np.ndarray]:
        """``(E, e0)`` of the ego's lowest positions at min(t_j, t_e) (shapes (n_grid, 3),
        (n_grid,)); ``t_e`` a grid time."""
        key = round(t_e / self.dt)
        if key not in self._ego:
            self._ego[key] = lin_positions(np.minimum(self.times, t_e), [],
                                           self.vehicle.u_min_m_s2, self.tau)
        return self._ego[key]


def entry_periods(touch: np.ndarray, in_band_now: bool) -> np.ndarray:
    """Per lane-command sequence (rows) the period in which the body enters the band: True at
    the first period of each run of periods that touch it (``touch`` (S, N): l > l_in at a
    sample or sub-step of period p), the first period only if the body is not in the band now."""
    touch = np.asarray(touch, bool)
    prev = np.concatenate([np.full((touch.shape[0], 1), bool(in_band_now)), touch[:, :-1]],
                          axis=1)
    return touch & ~prev


def sequence_link(ent: np.ndarray, ul_applied: int) -> tuple[np.ndarray, np.ndarray]:
    """The entry indicator of period p as an affine function of the lane commands,
    ``ent_p = c[p] @ ul + c0[p]``, exact for every single-switch sequence: row j of ``ent``
    (N+1, N) is the sequence that switches away from ``ul_applied`` at step j (row N: never),
    and sequence j's indicator is ul[j] - ul[j-1] (applied 0, ul[-1] = 0, row N: 1 - ul[N-1])
    or its mirror (applied 1)."""
    ent = np.asarray(ent, float)
    N = ent.shape[1]
    c = np.zeros((N, N))
    if ul_applied == 0:
        for m in range(N):  # ul[m] in ind_m (+) and ind_m+1 (-), ind_N = 1 - ul[N-1]
            c[:, m] = ent[m] - ent[m + 1]
        c0 = ent[N].copy()
    else:
        for m in range(N):  # ind_0 = 1 - ul[0], ind_j = ul[j-1] - ul[j], ind_N = ul[N-1]
            c[:, m] = ent[m + 1] - ent[m]
        c0 = ent[0].copy()
    return c, c0
