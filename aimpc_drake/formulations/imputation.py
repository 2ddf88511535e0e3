"""Imputing the NV's cost weights from its observed states (paper Section III).

Pure functions, no Drake systems.  ``docs/imputation.md`` derives every residual used here.

The *fit problem* (paper eq. "fit problem") is the NV's forward problem over the last r steps
i0 = k - r, ..., k - 1, with the observed state x(i0) fixed::

    min_{x(i0+1..k), u(i0..k-1)}  sum_i J_NV(alpha, x(i+1))
    s.t.  x(i+1) = Ad x(i) + Bd u(i)                      (exact ZOH, models.DiscreteModels)
          u(i) >= u_min,  u(i) <= m1 v(i) + b1,  u(i) <= m2 v(i) + b2

    J_NV = alpha_s (s - s_ref(t))^2 + alpha_v (v - v_ref)^2 + alpha_a a^2,
    s_ref(t) = s_ref0 + v_ref t  (t absolute time, s_ref0 the NV position at t = 0).

          g_ko(i) = 1 - ((s(i+1) - s_ego(i+1)) / a)^2 - ((l_nv - l_ego(i+1)) / b)^2 <= 0
                                                (the NV's keep-out, when ego states are given)

The keep-out is non-convex in s, but only its value and gradient at the observed point enter
the KKT residuals, and both are data: the constraint linearised at the observed point gives the
same first-order conditions, and the fit stays a convex QP with one more multiplier per step
(paper: the g_j(x_NV, x_Ego, u_NV)).  It is included at the steps where the ego is laterally
inside the ellipse's band (lateral term < 1), the only steps at which it can be active.

:func:`impute_weights` minimises the squared KKT residuals of this problem (Keshavarz, Wang and
Boyd 2011) over (alpha, lambda >= 0, nu), alpha on the simplex.  Departures from the paper:

* the stationarity residual is STACKED per time step and per primal variable, not summed over
  time (summed, different weight vectors cancel: PAPER-NOTES item 9, ``residual_form="summed"``
  reproduces the paper's literal form for comparison);
* stationarity w.r.t. the controls u(i) is included (u is a primal variable of the fit problem);
  controls are eliminated from the data through u(i) = (a(i+1) - e a(i)) / (1 - e);
* the residual is normalised by the size of the alpha-columns of the KKT matrix, so the objective
  (reported as ``residual``) is dimensionless and the solver's tolerances are relative.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions
from scipy.optimize import least_squares

from ..models import DiscreteModels
from ..params import MAX_ABS, NvMpcParams, RoadParams, VehicleParams
from .nv_qcqp import NvQcqp

RESIDUAL_FORMS = ("stacked", "summed")

# Smallest eigenvalue of the reduced Hessian (on the simplex, after eliminating nu and the free
# lambda) of the normalised residual below which alpha counts as not identifiable.  Measured on
# 300 random exactly-optimal r = 3 windows (docs/imputation.md): structurally degenerate windows
# give < 1e-10 (round-off), identifiable ones 1e-7 ... 1e-2; below ~1e-6 the estimate is
# recovered from exact data but is useless under 1 cm-level noise, so 1e-6 ("badly conditioned")
# is the default.
IDENT_TOL = 1e-6
# Below this excitation (max |s - s_ref|, |v - v_ref|, |a| over the window, in SI units) the data
# carry no information on alpha whatever the conditioning says.
EXCITATION_TOL = 1e-9
# Ellipse value (ds/a)^2 + (dl/b)^2 below which the NV's keep-out counts as possibly active
# (``keepout_near``), evaluated only at steps where the ego is laterally inside the band
# (lateral term (dl/b)^2 < 1): an ego elsewhere (e.g. on the ramp, (1/0.8)^2 = 1.56) can never
# make it active.  1.2: 10 % of the 12 m semi-axis (1.2 m) of longitudinal slack plus the NV
# plan's deviation from the ego's constant-speed projection over the NV's 1.2 s horizon.
KEEPOUT_CLOSE = 1.2
# Normalised residual at the best fit above which a window is flagged (``high_residual``):
# exactly optimal windows give < 1e-15 (tests), windows in which an unmodelled effect acted
# (the keep-out unfitted, receding-horizon re-planning) give 1e-5 ... 1e-2 (docs/imputation.md).
RESIDUAL_FLAG = 1e-6


@dataclass(frozen=True)
class ImputationResult:
    """Outcome of one imputation.

    Attributes:
        alpha: imputed weights (alpha_s, alpha_v, alpha_a), >= 0, summing to 1; NaN if the QP
            failed.
        residual: optimal value of the normalised residual objective (dimensionless).
        status: "ok", "degenerate" (alpha not identifiable from this window) or "solver_failed".
        identifiable: whether the reduced Hessian of the fit on the simplex is well conditioned.
        detail: human-readable explanation.
        ident_margin: smallest eigenvalue of that reduced Hessian (compared with IDENT_TOL).
        keepout_min: smallest ellipse value (ds/a)^2 + (dl/b)^2 of NV vs. ego over the steps of
            the window at which the ego is laterally inside the band ((dl/b)^2 < 1); inf if
            there is none; None if no ego states were given.
        keepout_near: some step has keepout_min < KEEPOUT_CLOSE (the keep-out possibly
            active; it is in the fit then).
        high_residual: the residual at the best fit exceeds the flag threshold: the data are
            not explained by the fit problem (see ``RESIDUAL_FLAG``).
    """

    alpha: np.ndarray
    residual: float
    status: str
    identifiable: bool
    detail: str
    ident_margin: float = float("nan")
    keepout_min: float | None = None
    keepout_near: bool = False
    high_residual: bool = False


# ---------------------------------------------------------------------------------------------
# Forward problem (used to make exactly optimal data)
# ---------------------------------------------------------------------------------------------

def _condensed(Ad: np.ndarray, Bd: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
    """X = F x0 + G u with X = [x(1); ...; x(r)] (3r) and u = [u(0..r-1)]."""
    n = Ad.shape[0]
    F = np.zeros((n * r, n))
    G = np.zeros((n * r, r))
    P = np.eye(n)
    for q in range(r):
        P = Ad @ P
        F[n * q:n * (q + 1)] = P
        for p in range(q + 1):
            G[n * q:n * (q + 1), p] = (np.linalg.matrix_power(Ad, q - p) @ Bd).ravel()
    return F, G


def _keepout_axes(keepout, nv_lane) -> tuple[float, float, float]:
    nvp = NvMpcParams()
    a, b = keepout or (nvp.ellipse_a_m, nvp.ellipse_b_lanes)
    return float(a), float(b), float(RoadParams().nv_lane if nv_lane is None else nv_lane)


def _qp_data(x0: np.ndarray, t0: float, alpha: np.ndarray, vehicle: VehicleParams, dt: float,
             r: int, v_ref: float, s_ref0: float, ego_states, keepout, nv_lane, ego_side):
    """The NV's horizon-r problem from x0 at t0 in the controls: min 1/2 u'Hu + f'u,
    C u <= d; also returns (F, G) with X = F x0 + G u."""
    m = _models(vehicle, dt)
    F, G = _condensed_cached(m, r)
    t = t0 + dt * np.arange(1, r + 1)
    ref = np.column_stack([s_ref0 + v_ref * t, np.full(r, v_ref), np.zeros(r)]).ravel()
    wdiag = np.tile(alpha, r)
    c0 = F @ x0 - ref
    H = 2 * G.T @ (wdiag[:, None] * G)
    f = 2 * G.T @ (wdiag * c0)
    # Inequalities C u <= d, three per step: u_min - u <= 0, u - m1 v - b1 <= 0, u - m2 v - b2.
    C = np.zeros((3 * r, r))
    d = np.zeros(3 * r)
    p = vehicle
    for q in range(r):
        C[3 * q, q] = -1.0
        d[3 * q] = -p.u_min_m_s2
        for j, (mj, bj) in enumerate(((p.m1_1_s, p.b1_m_s2), (p.m2_1_s, p.b2_m_s2)), start=1):
            C[3 * q + j, q] = 1.0
            if q == 0:
                d[3 * q + j] = bj + mj * x0[1]
            else:
                C[3 * q + j] -= mj * G[3 * (q - 1) + 1]
                d[3 * q + j] = bj + mj * (F[3 * (q - 1) + 1] @ x0)
    if ego_states is not None:
        ego = np.asarray(ego_states, dtype=float).reshape(r + 1, 5)
        a, b, lane = _keepout_axes(keepout, nv_lane)
        rows, rhs = [], []
        for q in range(r):
            w = ((lane - ego[q + 1, 3]) / b) ** 2
            if w >= 1.0:
                continue
            side = (np.sign(x0[0] - ego[q + 1, 0]) or 1.0) if ego_side is None \
                else float(np.broadcast_to(ego_side, (r,))[q])
            # side (F_s x0 + G_s u - s_ego) >= a sqrt(1 - w)  <=>  -side G_s u <= ...
            rows.append(-side * G[3 * q])
            rhs.append(side * (F[3 * q] @ x0 - ego[q + 1, 0]) - a * math.sqrt(1.0 - w))
        if rows:
            C = np.vstack([C, rows])
            d = np.concatenate([d, rhs])
    return H, f, C, d, F, G


# Module-level caches of this file (_CONDENSED, _MODELS, _PROGRAMS, _PROGRAMS_SUMMED,
# _SOFT_QCQP) are pure caches: keyed by immutable values, each entry a function of its key only
# (the fit programs' cost and bounds are fully re-set at every solve, with no warm start; the
# softened QCQP's weights, data and initial guess too), so no result depends on what was
# computed before (tests/test_caches.py).
_CONDENSED: dict[tuple[bytes, bytes, int], tuple[np.ndarray, np.ndarray]] = {}


def _condensed_cached(m: DiscreteModels, r: int) -> tuple[np.ndarray, np.ndarray]:
    key = (m.Ad_nv.tobytes(), m.Bd_nv.tobytes(), r)  # by value: never a reused object id
    if key not in _CONDENSED:
        _CONDENSED[key] = _condensed(m.Ad_nv, m.Bd_nv, r)
    return _CONDENSED[key]


def _kkt_point(H, f, C, d, active) -> tuple[np.ndarray, np.ndarray]:
    """Minimiser of 1/2 u'Hu + f'u with the constraints ``active`` as equalities, and their
    multipliers."""
    n, nA = H.shape[0], len(active)
    K = np.zeros((n + nA, n + nA))
    K[:n, :n] = H
    K[:n, n:] = C[active].T
    K[n:, :n] = C[active]
    sol = np.linalg.lstsq(K, np.concatenate([-f, d[active]]), rcond=None)[0]
    return sol[:n], sol[n:]


def _small_qp(H, f, C, d, tol: float = 1e-9) -> tuple[np.ndarray | None, str]:
    """Exact solution of a small strictly convex QP: a few active-set steps in numpy (add the
    most violated constraint, drop a negative multiplier), accepted only at a verified KKT point;
    otherwise Clarabel at tight tolerance, polished on its active set.  (None, reason) if
    infeasible."""
    active: list[int] = []
    for _ in range(4 * C.shape[0] + 4):
        u, mu = _kkt_point(H, f, C, d, active)
        if mu.size and mu.min() < -tol:
            active.pop(int(np.argmin(mu)))
            continue
        viol = C @ u - d
        worst = int(np.argmax(viol))
        if viol[worst] <= tol * max(1.0, abs(d[worst])):
            return u, ""
        if worst in active:
            break
        active.append(worst)
    prog = MathematicalProgram()
    uv = prog.NewContinuousVariables(H.shape[0], "u")
    prog.AddQuadraticCost(H, f, uv, is_convex=True)
    prog.AddLinearConstraint(C, np.full(C.shape[0], -np.inf), d, uv)
    opts = SolverOptions()
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        opts.SetOption(ClarabelSolver.id(), name, 1e-11)
    res = ClarabelSolver().Solve(prog, None, opts)
    if not res.is_success():
        return None, str(res.get_solution_result())
    u_opt = np.asarray(res.GetSolution(uv), dtype=float)
    act = list(np.flatnonzero(C @ u_opt - d > -1e-6))
    u_pol, mu = _kkt_point(H, f, C, d, act)
    if np.all(C @ u_pol - d <= 1e-9) and np.all(mu >= -1e-9):
        u_opt = u_pol
    return u_opt, ""


def forward_nv_window(x0: Sequence[float], t0: float, alpha: Sequence[float],
                      vehicle: VehicleParams, dt: float, r: int, v_ref: float,
                      s_ref0: float, ego_states: np.ndarray | None = None, *,
                      keepout: tuple[float, float] | None = None,
                      nv_lane: float | None = None,
                      ego_side: Sequence[float] | float | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Solve the NV's fit (forward) problem exactly from x0 at time t0 [s].

    With ``ego_states`` ((r+1, 5) [s, v, a, l, r_l] at t0, t0 + dt, ...; row 0 unused) the
    NV's keep-out is imposed at every step i = 1..r whose lateral term w = ((l_nv - l)/b)^2 is
    < 1, on one side of the ego: side(i) (s(i) - s_ego(i)) >= a sqrt(1 - w), side(i) =
    ``ego_side[i-1]`` (+1 NV ahead, -1 behind; default the side of x0).  On a fixed side the
    outside of the ellipse is a half-line, so this is the non-convex problem's optimum on that
    side, a convex QP.

    Returns (states (r+1, 3) [s, v, a] at t0, t0 + dt, ..., controls (r,) [m/s^2]), optimal
    to round-off (:func:`_small_qp`).  ``RuntimeError`` if infeasible.
    """
    x0 = np.asarray(x0, dtype=float).reshape(3)
    alpha = np.asarray(alpha, dtype=float).reshape(3)
    if not (isinstance(r, (int, np.integer)) and r >= 1):
        raise ValueError(f"r = {r!r} must be an integer >= 1")
    if np.any(alpha < 0) or alpha.sum() <= 0:
        raise ValueError(f"alpha = {alpha} must be >= 0 and not all zero")
    H, f, C, d, F, G = _qp_data(x0, t0, alpha, vehicle, dt, r, v_ref, s_ref0, ego_states,
                                keepout, nv_lane, ego_side)
    u_opt, why = _small_qp(H, f, C, d)
    if u_opt is None:
        raise RuntimeError(f"forward NV problem failed: {why}")
    X = (F @ x0 + G @ u_opt).reshape(r, 3)
    return np.vstack([x0, X]), u_opt


# ---------------------------------------------------------------------------------------------
# KKT residuals
# ---------------------------------------------------------------------------------------------

NC = 4  # inequality constraints per step: u_min, line 1, line 2, the NV's keep-out


def _kkt_rows(states: np.ndarray, t: np.ndarray, vehicle: VehicleParams, dt: float,
              v_ref: float, s_ref0: float, form: str,
              ego: np.ndarray | None = None, keepout: tuple[float, float, float] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Linear residual map r = M z, z = [alpha (3), nu (3r), lambda (NC r)].

    Returns (M, g, u, dev): g (r, NC) the constraint functions g_c <= 0 on data (the keep-out
    column is -inf where it is not included: no ego, or the ego laterally outside the band),
    u (r,) the eliminated controls, dev (r, 3) the deviations [s - s_ref, v - v_ref, a] at
    x(1..r).  Row layout (stacked): per step q, [d/du(q); d/dx(q+1) (3 rows)], then the NC r
    complementarity rows.  Summed: the 4 stationarity rows and the NC complementarity rows,
    each summed over q (the paper's literal eq. (residuals)).

    Keep-out (``ego`` (r+1, 5), ``keepout`` = (a, b, l_nv)): g_ko(q) = 1 - ((s(q+1) -
    s_e(q+1))/a)^2 - w(q+1), w = ((l_nv - l_e)/b)^2, with gradient -2 (s(q+1) - s_e(q+1))/a^2
    in the s-row of x(q+1); included where w(q+1) < 1.
    """
    r = states.shape[0] - 1
    m = _models(vehicle, dt)
    Ad, Bd = m.Ad_nv, m.Bd_nv.ravel()
    # u(q) from consecutive accelerations; Bd[2] = 1 - e exactly (a-row of the ZOH).
    e = Ad[2, 2]
    u = (states[1:, 2] - e * states[:-1, 2]) / Bd[2]
    v = states[:-1, 1]
    p = vehicle
    g = np.column_stack([p.u_min_m_s2 - u, u - p.m1_1_s * v - p.b1_m_s2,
                         u - p.m2_1_s * v - p.b2_m_s2, np.full(r, -np.inf)])
    dko = np.zeros(r)
    if ego is not None:
        a, b, lane = keepout
        w = ((lane - ego[1:, 3]) / b) ** 2
        ds = states[1:, 0] - ego[1:, 0]
        inc = w < 1.0
        g[inc, 3] = 1.0 - (ds[inc] / a) ** 2 - w[inc]
        dko[inc] = -2.0 * ds[inc] / a ** 2
    dev = np.column_stack([states[1:, 0] - (s_ref0 + v_ref * t[1:]),
                           states[1:, 1] - v_ref, states[1:, 2]])
    nz = 3 + (3 + NC) * r
    NU, LAM = 3, 3 + 3 * r
    stat = np.zeros((4 * r, nz))
    comp = np.zeros((NC * r, nz))
    dgdu = np.array([-1.0, 1.0, 1.0, 0.0])
    dgdv = np.array([0.0, -p.m1_1_s, -p.m2_1_s, 0.0])
    for q in range(r):
        ru = 4 * q               # stationarity w.r.t. u(q)
        rx = 4 * q + 1           # rows of stationarity w.r.t. x(q+1) = [s, v, a]
        lq = LAM + NC * q
        stat[ru, NU + 3 * q:NU + 3 * q + 3] = -Bd
        stat[ru, lq:lq + NC] = dgdu
        stat[rx:rx + 3, 0:3] = 2.0 * np.diag(dev[q])
        stat[rx:rx + 3, NU + 3 * q:NU + 3 * q + 3] = np.eye(3)
        stat[rx, lq + 3] = dko[q]   # the keep-out of step q constrains s(q+1)
        if q + 1 < r:  # x(q+1) drives x(q+2) and bounds u(q+1); x(k) (terminal) does neither
            stat[rx:rx + 3, NU + 3 * (q + 1):NU + 3 * (q + 2)] = -Ad.T
            stat[rx + 1, lq + NC:lq + 2 * NC] = dgdv
        gq = np.where(np.isfinite(g[q]), g[q], 0.0)
        comp[NC * q:NC * q + NC, lq:lq + NC] = np.diag(gq)
    if form == "summed":
        stat = stat.reshape(r, 4, nz).sum(axis=0)
        comp = comp.reshape(r, NC, nz).sum(axis=0)
    return np.vstack([stat, comp]), g, u, dev


class _FitProgram:
    """The imputation QP for one window size, built once; only the cost is updated per call."""

    def __init__(self, r: int):
        self.r = r
        self.nz = 3 + (3 + NC) * r
        prog = MathematicalProgram()
        self.alpha = prog.NewContinuousVariables(3, "alpha")
        self.nu = prog.NewContinuousVariables(3 * r, "nu")
        self.lam = prog.NewContinuousVariables(NC * r, "lambda")
        self.z = np.concatenate([self.alpha, self.nu, self.lam])
        self.alpha_box = prog.AddBoundingBoxConstraint(0.0, np.inf, self.alpha)
        prog.AddBoundingBoxConstraint(0.0, np.inf, self.lam)
        prog.AddLinearEqualityConstraint(np.ones((1, 3)), np.ones(1), self.alpha)
        self.cost = prog.AddQuadraticCost(np.eye(self.nz), np.zeros(self.nz), self.z,
                                          is_convex=True)
        self.prog = prog
        self.solver = ClarabelSolver()
        self.options = SolverOptions()
        for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
            self.options.SetOption(ClarabelSolver.id(), name, 1e-10)

    def solve(self, M: np.ndarray, alpha_fixed: np.ndarray | None = None):
        Q = 2.0 * M.T @ M
        self.cost.evaluator().UpdateCoefficients(Q, np.zeros(self.nz), 0.0, is_convex=True)
        if alpha_fixed is None:
            self.alpha_box.evaluator().set_bounds(np.zeros(3), np.full(3, np.inf))
        else:
            self.alpha_box.evaluator().set_bounds(alpha_fixed, alpha_fixed)
        res = self.solver.Solve(self.prog, None, self.options)
        if not res.is_success():
            return None, str(res.get_solution_result())
        return np.asarray(res.GetSolution(self.z), dtype=float), ""


_PROGRAMS: dict[int, _FitProgram] = {}
_MODELS: dict[tuple[VehicleParams, float], DiscreteModels] = {}


def _models(vehicle: VehicleParams, dt: float) -> DiscreteModels:
    """DiscreteModels cached per (vehicle, dt): the matrix exponential costs more than the QP."""
    key = (vehicle, float(dt))
    if key not in _MODELS:
        _MODELS[key] = DiscreteModels.build(vehicle, dt)
    return _MODELS[key]


def _program(r: int) -> _FitProgram:
    if r not in _PROGRAMS:
        _PROGRAMS[r] = _FitProgram(r)
    return _PROGRAMS[r]


def _polish(M: np.ndarray, z: np.ndarray, r: int, tol: float = 1e-7) -> np.ndarray:
    """Re-solve the QP exactly on the active set found by the interior-point solver.

    Components of alpha and lambda at their bound 0 are fixed; the rest solve
    min ||M_F z_F||^2 s.t. sum(alpha_F) = 1 by a KKT solve; a component that comes out negative
    is fixed at 0 and the solve repeated (a few active-set steps).  The polished point is kept
    only if it is feasible and does not increase the objective.
    """
    nz = z.size
    bounded = np.r_[0:3, 3 + 3 * r:nz]
    free = np.ones(nz, dtype=bool)
    free[bounded[z[bounded] <= tol]] = False
    best = z
    best_obj = float(np.sum((M @ z) ** 2))
    for _ in range(5):
        idx = np.flatnonzero(free)
        a_in = (idx < 3).astype(float)
        if not a_in.any():
            break
        n = idx.size
        Mf = M[:, idx]
        K = np.zeros((n + 1, n + 1))
        K[:n, :n] = 2 * Mf.T @ Mf
        K[:n, n] = a_in
        K[n, :n] = a_in
        rhs = np.zeros(n + 1)
        rhs[n] = 1.0
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
        zp = np.zeros(nz)
        zp[idx] = sol[:n]
        worst = bounded[np.argmin(zp[bounded])]
        if zp[worst] < -1e-9:
            free[worst] = False
            continue
        zp[bounded] = np.maximum(zp[bounded], 0.0)
        total = zp[:3].sum()
        if not total > 0.0:   # every weight at 0: no polished point on the simplex, keep z
            break             # (dividing gave NaNs, which the comparison below rejected)
        zp[:3] /= total
        obj = float(np.sum((M @ zp) ** 2))
        if obj <= best_obj + 1e-14:
            best = zp
        break
    return best


def _ident_margin(M: np.ndarray, z: np.ndarray, r: int, tol: float = 1e-7) -> float:
    """Smallest eigenvalue of the fit's reduced Hessian w.r.t. alpha on the simplex.

    nu and the lambda not pinned at 0 are minimised out (projection onto the orthogonal
    complement of their columns); a lambda is pinned if it is 0 and its gradient is positive.
    """
    nz = z.size
    grad = 2 * M.T @ (M @ z)
    lam_idx = np.arange(3 + 3 * r, nz)
    lam_free = lam_idx[(z[lam_idx] > tol) | (np.abs(grad[lam_idx]) <= tol)]
    W = M[:, np.r_[3:3 + 3 * r, lam_free]]
    N = np.array([[1.0, 1.0], [-1.0, 1.0], [0.0, -2.0]])
    N /= np.linalg.norm(N, axis=0)
    A = M[:, :3] @ N
    Qw, Rw = np.linalg.qr(W)
    keep = np.abs(np.diag(Rw)) > 1e-12 * max(1.0, np.abs(Rw).max())
    Qw = Qw[:, keep]
    R = A - Qw @ (Qw.T @ A)
    return float(np.linalg.eigvalsh(R.T @ R)[0])


def _check_window(states: np.ndarray, t: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    states = np.asarray(states, dtype=float)
    t = np.asarray(t, dtype=float).ravel()
    if states.ndim != 2 or states.shape[1] != 3 or states.shape[0] < 2:
        raise ValueError(f"states must have shape (r+1, 3) with r >= 1, got {states.shape}")
    if t.shape != (states.shape[0],):
        raise ValueError(f"t must have shape ({states.shape[0]},), got {t.shape}")
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(t))):
        raise ValueError("states and t must be finite")
    if not dt > 0:
        raise ValueError(f"dt = {dt!r} must be > 0")
    if np.any(np.abs(np.diff(t) - dt) > 1e-6 * max(1.0, dt)):
        raise ValueError(f"t must be uniformly spaced by dt = {dt} s, got steps {np.diff(t)}")
    return states, t


def _keepout_min(states: np.ndarray, ego: np.ndarray, a: float, b: float,
                 nv_lane: float) -> float:
    """Smallest ellipse value over the steps at which the ego is laterally inside the band."""
    w = ((nv_lane - ego[:, 3]) / b) ** 2
    val = ((states[:, 0] - ego[:, 0]) / a) ** 2 + w
    inside = w < 1.0
    return float(np.min(val[inside])) if np.any(inside) else math.inf


def impute_weights(states: np.ndarray, t: np.ndarray, vehicle: VehicleParams, dt: float,
                   v_ref: float, s_ref0: float, ego_states: np.ndarray | None = None, *,
                   residual_form: str = "stacked",
                   keepout: tuple[float, float] | None = None,
                   nv_lane: float | None = None,
                   ident_tol: float = IDENT_TOL,
                   fit_keepout: bool = True,
                   residual_flag: float = RESIDUAL_FLAG,
                   forgetting: float = 1.0) -> ImputationResult:
    """Impute the NV's weights from r+1 consecutive observed states.

    Args:
        states: (r+1, 3) observed NV states [s m, v m/s, a m/s^2] at times t.
        t: (r+1,) absolute times [s], uniformly spaced by dt.
        vehicle: the NV's parameters (tau_s, admissibility lines).
        dt: sampling time [s].
        v_ref: NV reference speed [m/s].
        s_ref0: NV reference position at t = 0 [m]: s_ref(t) = s_ref0 + v_ref t.
        ego_states: optional (r+1, 5) ego states [s, v, a, l, r_l] at the same times: the NV's
            keep-out around them enters the fit (``fit_keepout``) and sets ``keepout_min``.
        residual_form: "stacked" (default, per-time-step residuals) or "summed" (the paper's
            literal sum over time; not identifiable, kept for comparison).
        keepout: ellipse semi-axes (a m, b lanes); default NvMpcParams' values.
        nv_lane: the NV's lane position [lanes]; default RoadParams().nv_lane.
        ident_tol: the window is "degenerate" if the smallest eigenvalue of the reduced
            Hessian on the simplex (normalised residual) is below this.
        fit_keepout: include the keep-out in the KKT residuals (False: the fit without it,
            for comparison; the ego then only annotates).
        residual_flag: ``high_residual`` if the residual at the best fit exceeds this.
        forgetting: discount lambda in (0, 1] of the residuals: the rows of the step ending j
            steps before the newest sample are weighted by lambda^(j/2), so their squares count
            lambda^j (1: the paper's equal weights; stacked form only).

    Returns:
        ImputationResult.  Raises ValueError on malformed input.
    """
    states, t = _check_window(states, t, dt)
    if residual_form not in RESIDUAL_FORMS:
        raise ValueError(f"residual_form = {residual_form!r}: allowed {RESIDUAL_FORMS}")
    r = states.shape[0] - 1
    ko, ego, axes = None, None, None
    if ego_states is not None:
        ego = np.asarray(ego_states, dtype=float)
        if ego.shape != (r + 1, 5) or not np.all(np.isfinite(ego)):
            raise ValueError(f"ego_states must be finite with shape ({r + 1}, 5), got "
                             f"{ego.shape}")
        axes = _keepout_axes(keepout, nv_lane)
        ko = _keepout_min(states[1:], ego[1:], *axes)
    M, g, u, dev = _kkt_rows(states, t, vehicle, dt, v_ref, s_ref0, residual_form,
                             ego if fit_keepout else None, axes)
    if forgetting != 1.0:
        if not 0.0 < forgetting <= 1.0 or residual_form != "stacked":
            raise ValueError(f"forgetting = {forgetting!r}: allowed (0, 1] with the stacked form")
        M = M * discount_row_weights(r, forgetting)[:, None]
    scale = float(np.linalg.norm(M[:, :3]))
    excitation = float(np.max(np.abs(dev)))
    M = M / scale if scale > 0 else M
    prog = _program(r) if residual_form == "stacked" else _program_summed(r)
    try:
        z, why = prog.solve(M)
    except RuntimeError as exc:  # a solver may throw instead of reporting failure
        z, why = None, str(exc)
    if z is None:
        return ImputationResult(np.full(3, np.nan), float("nan"), "solver_failed", False,
                                f"imputation QP failed: {why}", keepout_min=ko)
    z = _polish(M, z, r)
    alpha = np.clip(z[:3], 0.0, None)
    alpha = alpha / alpha.sum()
    residual = float(np.sum((M @ z) ** 2))
    margin = _ident_margin(M, z, r)
    near = ko is not None and ko < KEEPOUT_CLOSE
    high = bool(residual > residual_flag)
    notes = []
    if near:
        notes.append(f"NV near the ego's keep-out (ellipse value {ko:.3f} < {KEEPOUT_CLOSE}): "
                     + ("fitted with its multiplier" if fit_keepout else
                        "NOT fitted, the estimate may be wrong"))
    if high:
        notes.append(f"high residual {residual:.3g} > {residual_flag:g}: the window is not "
                     f"explained by the fit problem")
    adm = g[:, :3]
    if np.any(adm > 1e-6):
        notes.append(f"data violate the admissibility lines by up to {adm.max():.3g} m/s^2")
    if ego is not None and np.any(g[:, 3] > 1e-6):
        notes.append(f"NV inside the ego's keep-out by up to {g[:, 3].max():.3g}")
    if excitation <= EXCITATION_TOL:
        ident, status = False, "degenerate"
        notes.insert(0, "no excitation: s = s_ref, v = v_ref, a = 0 over the window; every "
                        "alpha fits")
    elif margin < ident_tol:
        ident, status = False, "degenerate"
        notes.insert(0, f"alpha not identifiable: reduced Hessian on the simplex has "
                        f"eigenvalue {margin:.3g} < {ident_tol:g}")
    else:
        ident, status = True, "ok"
        notes.insert(0, f"identifiable (reduced-Hessian eigenvalue {margin:.3g})")
    return ImputationResult(alpha, residual, status, ident, "; ".join(notes), margin, ko,
                            near, high)


def step_weights(r: int, forgetting: float) -> np.ndarray:
    """Weights lambda^j of the r steps of a window, oldest first (j = steps before the newest)."""
    return float(forgetting) ** np.arange(r - 1, -1, -1, dtype=float)


def discount_row_weights(r: int, forgetting: float) -> np.ndarray:
    """Row weights of the stacked KKT map (:func:`_kkt_rows`): sqrt(lambda^j) on each step's 4
    stationarity rows and NC complementarity rows."""
    w = np.sqrt(step_weights(r, forgetting))
    return np.concatenate([np.repeat(w, 4), np.repeat(w, NC)])


_PROGRAMS_SUMMED: dict[int, _FitProgram] = {}


def _program_summed(r: int) -> _FitProgram:
    # Same variables and constraints; a separate instance so the two forms never share state.
    if r not in _PROGRAMS_SUMMED:
        _PROGRAMS_SUMMED[r] = _FitProgram(r)
    return _PROGRAMS_SUMMED[r]


def residual_at_alpha(states: np.ndarray, t: np.ndarray, vehicle: VehicleParams, dt: float,
                      v_ref: float, s_ref0: float, alpha: Sequence[float], *,
                      residual_form: str = "stacked") -> float:
    """Smallest normalised residual objective over (nu, lambda >= 0) with alpha held fixed.

    Zero for every alpha that explains the data exactly; used to show that the summed form
    admits wrong weights.
    """
    states, t = _check_window(states, t, dt)
    if residual_form not in RESIDUAL_FORMS:
        raise ValueError(f"residual_form = {residual_form!r}: allowed {RESIDUAL_FORMS}")
    alpha = np.asarray(alpha, dtype=float).reshape(3)
    if np.any(alpha < 0) or abs(alpha.sum() - 1) > 1e-9:
        raise ValueError(f"alpha = {alpha} must be >= 0 and sum to 1")
    r = states.shape[0] - 1
    M = _kkt_rows(states, t, vehicle, dt, v_ref, s_ref0, residual_form)[0]
    scale = float(np.linalg.norm(M[:, :3]))
    M = M / scale if scale > 0 else M
    prog = _program(r) if residual_form == "stacked" else _program_summed(r)
    z, why = prog.solve(M, alpha_fixed=alpha)
    # Restore the free alpha bounds for the next impute_weights call.
    prog.alpha_box.evaluator().set_bounds(np.zeros(3), np.full(3, np.inf))
    if z is None:
        raise RuntimeError(f"residual QP failed: {why}")
    return float(np.sum((M @ z) ** 2))


# ---------------------------------------------------------------------------------------------
# CSV helper for the CLI
# ---------------------------------------------------------------------------------------------

_REQUIRED = ("t", "s", "v", "a")
_EGO = ("ego_s", "ego_v", "ego_l")
#: The columns :func:`write_observation_csv` writes and :func:`impute_csv` reads.
CSV_COLUMNS = _REQUIRED + _EGO

#: What became of a window's estimate: the online estimator's names (its ``estimator_status``
#: codes index this tuple; ``aimpc run --json`` counts them), also used by :func:`impute_csv`.
ESTIMATE_STATUSES = ("WINDOW_FILLING", "UPDATED", "KEPT_DEGENERATE", "KEPT_SOLVER_FAILED",
                     "KEPT_BAD_INPUT", "HIGH_RESIDUAL", "CHANGE_DETECTED")


def estimate_status(fit_status: str, high_residual: bool) -> str:
    """The estimator's name for a fitted window (with its default policy ``keep``): ``UPDATED``
    or ``HIGH_RESIDUAL`` (the estimate is updated, flagged), ``KEPT_DEGENERATE`` /
    ``KEPT_SOLVER_FAILED`` (not fitted: the previous estimate is held)."""
    if fit_status == "ok":
        return "HIGH_RESIDUAL" if high_residual else "UPDATED"
    return "KEPT_DEGENERATE" if fit_status == "degenerate" else "KEPT_SOLVER_FAILED"


def write_observation_csv(path: str | Path, t, nv, ego=None) -> Path:
    """Write observed NV states (and the ego's, for the keep-out) as the CSV :func:`impute_csv`
    reads: ``t,s,v,a[,ego_s,ego_v,ego_l]``; ``nv`` (n, 3), ``ego`` (n, 5) ego states [s, v, a,
    l, r_l] or None.  Full precision (``%.17g``), so the round trip is exact."""
    path = Path(path)
    t, nv = np.asarray(t, float).reshape(-1), np.asarray(nv, float).reshape(-1, 3)
    cols = [t, nv[:, 0], nv[:, 1], nv[:, 2]]
    header = list(_REQUIRED)
    if ego is not None:
        ego = np.asarray(ego, float).reshape(-1, 5)
        cols += [ego[:, 0], ego[:, 1], ego[:, 3]]
        header += list(_EGO)
    rows = np.column_stack(cols)
    path.write_text(",".join(header) + "\n" + "".join(
        ",".join(f"{x:.17g}" for x in row) + "\n" for row in rows))
    return path
V_NOISE_M_S = 0.5   # recorded speeds may leave [0, v_max] by this much (measurement noise)
A_MAX_ABS_M_S2 = 20.0  # |recorded acceleration|: 2 g, beyond any car
L_RANGE = (-1.0, 3.0)  # recorded ego lane position [lane units]: the road is lanes 0..2


def _read_csv(path: str | Path) -> dict[str, np.ndarray]:
    path = Path(path)
    try:
        regular = path.is_file()  # not a directory, FIFO or device (a FIFO would block)
    except (OSError, ValueError):
        regular = False
    if not regular:
        raise ValueError(f"{str(path)[:200]}: not a readable regular file")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's BOM is not a column name
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read as UTF-8 text: {exc}") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    if not rows:
        raise ValueError(f"{path}: empty file (expected a header with columns "
                         f"{', '.join(_REQUIRED)})")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in _REQUIRED if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is "
                         f"{', '.join(header)}")
    ego_present = [c for c in _EGO if c in header]
    if ego_present and len(ego_present) != len(_EGO):
        raise ValueError(f"{path}: ego columns must come together ({', '.join(_EGO)}), got "
                         f"only {', '.join(ego_present)}")
    cols = list(_REQUIRED) + (list(_EGO) if ego_present else [])
    where = {c: header.index(c) for c in cols}
    data = {c: [] for c in cols}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: row {lineno} has {len(row)} fields, header has "
                             f"{len(header)}")
        for c in cols:
            cell = row[where[c]].strip()
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(f"{path}: row {lineno}, column {c}: {cell!r} is not a "
                                 f"number") from None
            if not math.isfinite(value):
                raise ValueError(f"{path}: row {lineno}, column {c}: {cell!r} is not finite")
            data[c].append(value)
    out = {c: np.asarray(vals, dtype=float) for c, vals in data.items()}
    if out["t"].size < 2:
        raise ValueError(f"{path}: need at least 2 data rows, got {out['t'].size}")
    return out


def _check_envelope(path, data: dict[str, np.ndarray], vehicle: VehicleParams) -> None:
    """Recorded values a car can have: ``ValueError`` naming the first row outside."""
    vmax = vehicle.v_max_m_s
    limits = {"t": (-MAX_ABS, MAX_ABS, "s"), "s": (-MAX_ABS, MAX_ABS, "m"),
              "v": (-V_NOISE_M_S, vmax + V_NOISE_M_S, "m/s"),
              "a": (-A_MAX_ABS_M_S2, A_MAX_ABS_M_S2, "m/s^2"),
              "ego_s": (-MAX_ABS, MAX_ABS, "m"),
              "ego_v": (-V_NOISE_M_S, vmax + V_NOISE_M_S, "m/s"),
              "ego_l": (*L_RANGE, "lanes")}
    for col, values in data.items():
        lo, hi, unit = limits[col]
        bad = (values < lo) | (values > hi)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(f"{path}: row {i + 2}, column {col} = {values[i]:g} is out of "
                             f"range: allowed [{lo:g}, {hi:g}] {unit}")


def impute_csv(path: str | Path, dt: float, v_ref: float, window: int | str = 3, *,
               vehicle: VehicleParams | None = None,
               alpha0: Sequence[float] = (1 / 3, 1 / 3, 1 / 3),
               fit: str = "window") -> dict:
    """Impute the NV's weights from a CSV of observed states.

    ``fit``: "window" (the paper's open-loop window fit, :func:`impute_weights`) or
    "receding" (:func:`impute_receding`, the NV's horizon ``NvMpcParams().T``; the residual
    reported is then its RMS command error [m/s^2]).

    Columns ``t,s,v,a`` (s, m/s, m, m/s^2) are required; ``ego_s,ego_v,ego_l`` are optional and
    put the NV's keep-out around the ego into the fit (lateral rate taken as 0).  Rows must be
    uniformly spaced by ``dt``.  The
    reference is s_ref(t) = s(t0) + v_ref (t - t0), t0 the first row.

    Args:
        window: an int r (sliding windows of r+1 rows, one estimate per window end) or "full"
            (one fit over the whole file).  A degenerate or failed window keeps the previous
            estimate (``alpha0`` before the first good one), as the online estimator does.

    Returns:
        dict with ``alpha_history`` (list of [t, a_s, a_v, a_a]), ``alpha_final`` ([a_s, a_v,
        a_a]), ``status_history`` (per window, the estimator's names of
        :func:`estimate_status`: ``UPDATED``, ``HIGH_RESIDUAL``, ``KEPT_DEGENERATE``,
        ``KEPT_SOLVER_FAILED``), ``fit_status_history`` (the fit's own "ok" / "degenerate" /
        "solver_failed" / "failed"), ``residual_history``, ``keepout_near_history`` (per
        window: the ego came near the NV's keep-out, ``KEEPOUT_CLOSE``; None without ego
        columns or for the receding fit) and ``keepout_in_fit`` (ego columns were given).
    """
    vehicle = vehicle or VehicleParams()
    if fit not in ("window", "receding"):
        raise ValueError(f"fit = {fit!r}: allowed 'window' or 'receding'")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} must be a number > 0")
    vmax = vehicle.v_admissible_max()
    if not (isinstance(v_ref, (int, float)) and math.isfinite(v_ref) and 0 <= v_ref <= vmax):
        raise ValueError(f"v_ref = {v_ref!r} is out of range: allowed [0, {vmax:g}] m/s "
                         f"(admissible envelope)")
    data = _read_csv(path)
    _check_envelope(path, data, vehicle)
    t = data["t"]
    steps = np.diff(t)
    if np.any(steps <= 0):
        raise ValueError(f"{path}: t must be strictly increasing (row {int(np.argmax(steps <= 0)) + 3})")
    bad = np.abs(steps - dt) > 1e-6 * max(1.0, dt) + 1e-9 * np.abs(t[1:])
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"{path}: t must be uniform with step dt = {dt} s; step {steps[i]} s "
                         f"before row {i + 3}")
    n = t.size
    if window == "full":
        r = n - 1
    elif isinstance(window, (int, np.integer)) and not isinstance(window, bool) and window >= 1:
        r = int(window)
        if n < r + 1:
            raise ValueError(f"{path}: window r = {r} needs at least {r + 1} rows, got {n}")
    else:
        raise ValueError(f"window = {window!r}: allowed an integer r >= 1 or 'full'")
    states = np.column_stack([data["s"], data["v"], data["a"]])
    ego = None
    if "ego_s" in data:
        ego = np.column_stack([data["ego_s"], data["ego_v"], np.zeros(n), data["ego_l"],
                               np.zeros(n)])
    # Reference origin at t = 0 such that s_ref(t0) = s(t0).
    s_ref0 = float(states[0, 0] - v_ref * t[0])
    alpha = np.asarray(alpha0, dtype=float)
    history, statuses, fit_statuses, residuals, near = [], [], [], [], []
    for k in range(r, n):
        sl = slice(k - r, k + 1)
        e = None if ego is None else ego[sl]
        if fit == "receding":
            rh = impute_receding(states[sl], t[sl], vehicle, dt, v_ref, s_ref0, e,
                                 T=NvMpcParams().T)
            status, est, resid = rh.status, rh.alpha, rh.rms_u
            high, close = bool(rh.rms_u > RH_FLAG_M_S2), None
        else:
            res = impute_weights(states[sl], t[sl], vehicle, dt, v_ref, s_ref0, e)
            status, est, resid = res.status, res.alpha, res.residual
            high, close = res.high_residual, (None if e is None else bool(res.keepout_near))
        if status == "ok":
            alpha = est
        history.append([float(t[k]), *map(float, alpha)])
        statuses.append(estimate_status(status, high))
        fit_statuses.append(status)
        residuals.append(resid)
        near.append(close)
    return {"alpha_history": history, "alpha_final": [float(a) for a in alpha],
            "status_history": statuses, "fit_status_history": fit_statuses,
            "residual_history": residuals, "keepout_near_history": near,
            "keepout_in_fit": ego is not None}


# ---------------------------------------------------------------------------------------------
# Receding-horizon inverse problem
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RecedingFit:
    """Outcome of :func:`impute_receding`.

    Attributes:
        alpha: weights (>= 0, sum 1) whose horizon-T MPC best reproduces the observed commands.
        rms_u: RMS over the fitted steps of u0*(alpha) - u_obs [m/s^2].
        rms_u_grid: the same at the best grid point, before the local refinement.
        steps: number of steps fitted (steps whose forward problem was infeasible for every
            weight tried, i.e. where the NV must have used its softened keep-out, are left out).
        status: "ok", "degenerate" (another weight vector at least ``DEGENERATE_DIST`` away
            reproduces the data within twice the best RMS + 1e-9) or "failed".
        detail: human-readable notes.
    """

    alpha: np.ndarray
    rms_u: float
    rms_u_grid: float
    steps: int
    status: str
    detail: str
    #: with ``prior`` given and a degenerate fit: ``prior`` if it reproduces the commands as
    #: well as the fit (within the tie test), else the grid point nearest ``prior`` (max norm)
    #: among those that do, or the fit; else None
    nearest: np.ndarray | None = None


# RMS command error [m/s^2] above which a receding-horizon fit counts as a high residual: the
# simulated NV's own solver tolerance gives ~1e-5 (study C), a wrong model 1e-2 and more.
RH_FLAG_M_S2 = 1e-3
DEGENERATE_DIST = 0.1  # simplex distance (max |delta alpha|) of a rival fit that flags a tie


def ego_projection(ego0: np.ndarray, dt: float, T: int) -> np.ndarray:
    """The NV's view of the ego over its horizon: (T+1, 5) rows at 0, dt, ..., T dt, constant
    speed and constant lateral rate from ``ego0`` (as in ``NvQcqp.ego_projection``)."""
    k = dt * np.arange(T + 1)
    e = np.asarray(ego0, dtype=float).reshape(5)
    return np.column_stack([e[0] + e[1] * k, np.full(T + 1, e[1]), np.zeros(T + 1),
                            e[3] + e[4] * k, np.full(T + 1, e[4])])


class _SoftStep:
    """A step at which no keep-out side is feasible: the NV's softened QCQP
    (``NvQcqp.solve_softened``: the slack sigma >= 0 with the exact L1 penalty
    ``slack_weight``, solved from the brake and accelerate guesses, the better kept) gives the
    first command for each alpha."""

    def __init__(self, x0, t0, ego0, vehicle, dt, T, v_ref, s_ref0, keepout, nv_lane,
                 slack_weight):
        self.x0, self.t0, self.ego0, self.s_ref0 = x0, float(t0), np.asarray(ego0, float), s_ref0
        self.key = (vehicle, float(dt), int(T), float(v_ref), tuple(keepout), float(nv_lane),
                    float(slack_weight))
        self._memo: dict[bytes, float] = {}

    def first_input(self, alpha: np.ndarray) -> float:
        a = np.asarray(alpha, dtype=float)
        k = np.round(a, 12).tobytes()
        if k not in self._memo:
            nv = _soft_qcqp(self.key)
            nv.set_weights(a)
            sol = nv.solve_softened(self.x0, self.t0, self.ego0, self.s_ref0)
            self._memo[k] = math.nan if sol is None else sol.u0
        return self._memo[k]


_SOFT_QCQP: dict[tuple, object] = {}


def _soft_qcqp(key: tuple):
    """One NV QCQP per model (pure cache: every solve re-sets weights and data)."""
    if key not in _SOFT_QCQP:
        vehicle, dt, T, v_ref, (a, b), lane, w = key
        p = replace(NvMpcParams(), dt_s=dt, T=T, ellipse_a_m=a, ellipse_b_lanes=b,
                    ego_slack_weight=w)
        _SOFT_QCQP[key] = NvQcqp(vehicle, p, v_ref, 0.0, lane, q=(1 / 3, 1 / 3, 1 / 3))
    return _SOFT_QCQP[key]


def _first_input_parts(x0, t0: float, vehicle: VehicleParams, dt: float, T: int, v_ref: float,
                       s_ref0: float, ego0=None, keepout=None, nv_lane=None,
                       soft_keepout: bool = False, slack_weight: float | None = None) -> list:
    """The alpha-independent data of the NV's horizon-T problem from x0 at t0: one entry per
    keep-out side tried, (H_k (3, T, T), f_k (3, T), C, d) with H = sum_k alpha_k H_k,
    f = sum_k alpha_k f_k (the cost is linear in alpha).  With ``soft_keepout``, where no side
    is feasible, one ``_SoftStep`` instead (the NV's softened problem, penalty
    ``slack_weight``, default ``NvMpcParams.ego_slack_weight``)."""
    x0 = np.asarray(x0, dtype=float).reshape(3)
    ego = None if ego0 is None else ego_projection(ego0, dt, T)
    sides = [None]
    if ego is not None:
        _, b, lane = _keepout_axes(keepout, nv_lane)
        if np.any(((lane - ego[1:, 3]) / b) ** 2 < 1.0):
            sides = [1.0, -1.0]
        else:
            ego = None
    parts = []
    for side in sides:
        Hs, fs = [], []
        for k in range(3):
            H, f, C, d, _, _ = _qp_data(x0, t0, np.eye(3)[k], vehicle, dt, T, v_ref, s_ref0,
                                        ego, keepout, nv_lane, side)
            Hs.append(H)
            fs.append(f)
        Hs, fs = np.array(Hs), np.array(fs)
        # Feasibility does not depend on alpha: a side infeasible for one weight vector is
        # infeasible for all, so it is tried once here, not at every alpha.
        if _small_qp(Hs.mean(axis=0), fs.mean(axis=0), C, d)[0] is not None:
            parts.append((Hs, fs, C, d))
    if not parts and soft_keepout and ego is not None:
        a, b, lane = _keepout_axes(keepout, nv_lane)
        w = NvMpcParams().ego_slack_weight if slack_weight is None else float(slack_weight)
        parts.append(_SoftStep(x0, t0, ego0, vehicle, dt, T, v_ref, s_ref0, (a, b), lane, w))
    return parts


def _first_input_from_parts(parts: list, alpha: np.ndarray) -> float:
    if len(parts) == 1 and isinstance(parts[0], _SoftStep):
        return parts[0].first_input(alpha)
    best = (math.inf, math.nan)
    for Hs, fs, C, d in parts:
        H = np.tensordot(alpha, Hs, axes=1)
        f = alpha @ fs
        u, _ = _small_qp(H, f, C, d)
        if u is None:
            continue
        cost = 0.5 * u @ H @ u + f @ u
        if cost < best[0]:
            best = (cost, float(u[0]))
    return best[1]


def nv_mpc_first_input(x0, t0: float, alpha, vehicle: VehicleParams, dt: float, T: int,
                       v_ref: float, s_ref0: float, ego0=None, *,
                       keepout: tuple[float, float] | None = None,
                       nv_lane: float | None = None, soft_keepout: bool = False,
                       slack_weight: float | None = None) -> float:
    """First command of the NV's horizon-T MPC from x0 at t0 with weights alpha.

    The model of ``formulations.nv_qcqp`` without the speed bounds 0 <= v <= v_max (never
    active in the scenarios): the ego (if given) projected at constant speed and lateral rate;
    where its keep-out is laterally relevant both sides (NV ahead of / behind the ego at every
    step) are solved and the cheaper feasible one is kept (the QCQP's best local optimum).
    If no side is feasible the NV softens its keep-out: with ``soft_keepout`` its softened
    problem gives the command (``_SoftStep``), else NaN.
    """
    alpha = np.asarray(alpha, dtype=float).reshape(3)
    parts = _first_input_parts(x0, t0, vehicle, dt, T, v_ref, s_ref0, ego0, keepout, nv_lane,
                               soft_keepout, slack_weight)
    return _first_input_from_parts(parts, alpha / alpha.sum())


def nv_mpc_first_input_map(x0, t0: float, vehicle: VehicleParams, dt: float, T: int,
                           v_ref: float, s_ref0: float, ego0=None, *,
                           keepout: tuple[float, float] | None = None,
                           nv_lane: float | None = None, soft_keepout: bool = False,
                           slack_weight: float | None = None):
    """``nv_mpc_first_input`` as a function of the weights alone (alpha -> u0, alpha on the
    simplex), its alpha-independent data formed once: for many weights at one step."""
    parts = _first_input_parts(x0, t0, vehicle, dt, T, v_ref, s_ref0, ego0, keepout, nv_lane,
                               soft_keepout, slack_weight)
    return lambda alpha: _first_input_from_parts(parts, np.asarray(alpha, dtype=float))


def observed_command(x_prev, x_now, vehicle: VehicleParams, dt: float) -> float:
    """The command held between two consecutive samples [m/s^2], from the exact a-row of the
    ZOH: u = (a(k+1) - e a(k)) / (1 - e), e = exp(-dt / tau)."""
    m = _models(vehicle, dt)
    e = m.Ad_nv[2, 2]
    return (float(x_now[2]) - e * float(x_prev[2])) / float(m.Bd_nv.ravel()[2])


def simplex_grid(n: int) -> np.ndarray:
    """The points (i, j, n - i - j) / n of the simplex, step 1/n."""
    pts = [(i / n, j / n, (n - i - j) / n) for i in range(n + 1) for j in range(n + 1 - i)]
    return np.array(pts)


def impute_receding(states: np.ndarray, t: np.ndarray, vehicle: VehicleParams, dt: float,
                    v_ref: float, s_ref0: float, ego_states: np.ndarray | None = None, *,
                    T: int = 3, keepout: tuple[float, float] | None = None,
                    nv_lane: float | None = None, grid: int = 20,
                    forgetting: float = 1.0, prior=None, soft_keepout: bool = False,
                    slack_weight: float | None = None) -> RecedingFit:
    """Fit the NV's weights to a RECEDING-HORIZON driver (docs/imputation.md).

    Each observed command u_obs(j) = (a(j+1) - e a(j)) / (1 - e), j = 0..r-1, is taken as the
    first input of the NV's horizon-T MPC solved from the observed x(j) at t(j) (with the ego
    observed at t(j), projected).  The stationarity of that problem at its first input involves
    the planned tail x(2..T), which is never observed (only its first step is executed), so it
    cannot be written with state data alone as a fit linear in alpha; the tail is instead a
    function of alpha (the forward solve), and the fit is

        min_{alpha in simplex}  sum_j (u0*(alpha; x(j), t(j), ego(j)) - u_obs(j))^2,

    a 2-D non-convex problem: a grid on the simplex (step 1/``grid``) then a bounded
    least-squares refinement from the best grid point (scipy ``least_squares``).  Exact
    receding-horizon data of the model give back the weights to round-off (tests).
    ``forgetting`` lambda in (0, 1]: step j steps before the newest counts lambda^j in the sum
    (the RMS reported is the weighted one).  ``prior`` (weights): see ``RecedingFit.nearest``.
    ``soft_keepout``: a step at which no keep-out side is feasible is fitted with the NV's
    softened problem (``nv_mpc_first_input``) instead of being left out.
    """
    if not 0.0 < forgetting <= 1.0:
        raise ValueError(f"forgetting = {forgetting!r}: allowed (0, 1]")
    states, t = _check_window(states, t, dt)
    r = states.shape[0] - 1
    ego = None
    if ego_states is not None:
        ego = np.asarray(ego_states, dtype=float)
        if ego.shape != (r + 1, 5) or not np.all(np.isfinite(ego)):
            raise ValueError(f"ego_states must be finite with shape ({r + 1}, 5), got "
                             f"{ego.shape}")
    if not (isinstance(T, (int, np.integer)) and 1 <= T <= 50):
        raise ValueError(f"T = {T!r} must be an integer in [1, 50]")
    m = _models(vehicle, dt)
    e = m.Ad_nv[2, 2]
    u_obs = (states[1:, 2] - e * states[:-1, 2]) / m.Bd_nv.ravel()[2]

    parts = [_first_input_parts(states[j], t[j], vehicle, dt, T, v_ref, s_ref0,
                                None if ego is None else ego[j], keepout, nv_lane,
                                soft_keepout, slack_weight)
             for j in range(r)]

    def pred(alpha, steps):
        a = np.asarray(alpha, dtype=float)
        a = a / a.sum()
        return np.array([_first_input_from_parts(parts[j], a) for j in steps])

    G = simplex_grid(grid)
    P = np.array([pred(a, range(r)) for a in G])        # (points, r)
    usable = np.flatnonzero(np.all(np.isfinite(P), axis=0))
    notes = []
    if usable.size < r:
        notes.append(f"{r - usable.size} step(s) left out: infeasible for every weight (the "
                     f"NV softened its keep-out)" + (", and its softened problem failed"
                                                     if soft_keepout else ""))
    if usable.size == 0:
        return RecedingFit(np.full(3, np.nan), math.nan, math.nan, 0, "failed",
                           "; ".join(notes) or "no usable step")
    wts = step_weights(r, forgetting)[usable]
    sw = np.sqrt(wts / wts.mean())
    err = (P[:, usable] - u_obs[usable]) * sw
    rms = np.sqrt(np.mean(err ** 2, axis=1))
    i = int(np.nanargmin(rms))
    a0 = G[i]

    def resid(y):
        a = np.clip(y, 0.0, None)
        if a.sum() <= 0:
            return np.full(usable.size + 1, 1e3)
        p = pred(a, usable)
        p = np.where(np.isfinite(p), p, u_obs[usable] + 10.0)
        return np.concatenate([(p - u_obs[usable]) * sw, [a.sum() - 1.0]])

    sol = least_squares(resid, a0, bounds=(0.0, 1.0), method="trf", x_scale=1.0,
                        ftol=1e-14, xtol=1e-14, gtol=1e-14, max_nfev=100, diff_step=1e-7)
    alpha = np.clip(sol.x, 0.0, None)
    alpha = alpha / alpha.sum()
    alpha[alpha < 1e-9] = 0.0
    alpha = alpha / alpha.sum()
    fit_err = (pred(alpha, usable) - u_obs[usable]) * sw
    rms_fit = float(np.sqrt(np.mean(fit_err ** 2)))
    if not rms_fit <= rms[i]:
        alpha, rms_fit = a0, float(rms[i])
    far = np.max(np.abs(G - alpha), axis=1) >= DEGENERATE_DIST
    good = rms <= 2.0 * rms_fit + 1e-9
    tie = bool(np.any(far & good))
    status = "degenerate" if tie else "ok"
    near = None
    if tie:
        notes.insert(0, "another weight vector >= 0.1 away fits as well: not identifiable")
        if prior is not None:
            pa = np.asarray(prior, dtype=float).reshape(3)
            pe = (pred(pa, usable) - u_obs[usable]) * sw
            if np.all(np.isfinite(pe)) and np.sqrt(np.mean(pe ** 2)) <= 2.0 * rms_fit + 1e-9:
                near = pa / pa.sum()
            else:
                cand = np.vstack([G[good], alpha])
                near = cand[int(np.argmin(np.max(np.abs(cand - pa), axis=1)))].copy()
    return RecedingFit(alpha, rms_fit, float(rms[i]), int(usable.size), status,
                       "; ".join(notes), near)


# ---------------------------------------------------------------------------------------------
# The set of weights the data cannot tell apart (receding-horizon model)
# ---------------------------------------------------------------------------------------------

#: [m/s^2] a step counts in an equivalence set only if the model's plan with the true weights
#: reproduces the observed command to this (the receding fit's model is exact for the simulated
#: NV to ~1e-5; a softened keep-out or a speed bound leaves it)
EQUIV_U_TOL = 1e-3
#: relative tolerance of the stationarity rows of an equivalence set (the true plan satisfies
#: them to round-off, ~1e-12 of the gradients' size)
EQUIV_KKT_TOL = 1e-7


@dataclass(frozen=True)
class EquivalentWeights:
    """The weights that make the NV plan as it did with weights ``q`` over a window of steps
    (:func:`equivalent_weights`): a polytope of the simplex, given by the stationarity of the
    NV's horizon-T MPC at each step's true plan u*_j (linear in alpha):

        sum_k alpha_k (H_k u*_j + f_k) + C_Aj' lambda_j = 0,  lambda_j >= 0,  alpha in simplex,

    with A_j the constraints active in u*_j.  The QP is strictly convex, so every alpha of the
    set has u*_j as its only optimum: it predicts the same NV motion at every step of the window
    (on the keep-out side the true plan takes).

    Attributes:
        rows: per used step (G_j (T, 3), C_Aj' (T, n_Aj)).
        steps: steps used; skipped: steps left out (the model's plan with ``q`` misses the
            observed command by more than ``EQUIV_U_TOL``, or no side is feasible).
        on_bound: used steps whose first command is on a bound (u_min or an admissibility
            line m v + b): there the constraint, not the cost, sets the command.
    """

    rows: tuple
    steps: int
    skipped: int
    on_bound: int

    def _lp(self, c: np.ndarray, extra_ub=None, extra_rhs=None, n_extra: int = 0):
        from scipy.optimize import linprog

        n_lam = sum(Ca.shape[1] for _, Ca in self.rows)
        n = 3 + n_lam + n_extra
        A_ub, b_ub = [], []
        col = 3
        for G, Ca in self.rows:
            tol = EQUIV_KKT_TOL * max(1.0, float(np.max(np.abs(G))))
            blk = np.zeros((G.shape[0], n))
            blk[:, :3] = G
            blk[:, col:col + Ca.shape[1]] = Ca
            col += Ca.shape[1]
            A_ub += [blk, -blk]
            b_ub += [np.full(G.shape[0], tol)] * 2
        if extra_ub is not None:
            A_ub.append(extra_ub)
            b_ub.append(extra_rhs)
        A_eq = np.zeros((1, n))
        A_eq[0, :3] = 1.0
        bounds = [(0.0, 1.0)] * 3 + [(0.0, None)] * (n_lam + n_extra)
        res = linprog(np.concatenate([c, np.zeros(n - len(c))]) if len(c) < n else c,
                      A_ub=np.vstack(A_ub) if A_ub else None,
                      b_ub=np.concatenate(b_ub) if b_ub else None, A_eq=A_eq, b_eq=[1.0],
                      bounds=bounds, method="highs")
        return res

    def distance(self, alpha) -> float:
        """max-norm distance [simplex units] from ``alpha`` to the set (an LP); inf if empty,
        0 for a set of no steps (the whole simplex)."""
        return self.nearest(alpha)[0]

    def nearest(self, alpha) -> tuple[float, np.ndarray | None]:
        """(max-norm distance, a point of the set at that distance) from ``alpha``; (inf,
        None) if the set is empty."""
        a = np.asarray(alpha, dtype=float).reshape(3)
        if not self.rows:
            return 0.0, a.copy()
        n_lam = sum(Ca.shape[1] for _, Ca in self.rows)
        n = 3 + n_lam + 1
        E = np.zeros((6, n))
        E[:3, :3], E[3:, :3] = np.eye(3), -np.eye(3)
        E[:, -1] = -1.0
        c = np.zeros(n)
        c[-1] = 1.0
        res = self._lp(c, E, np.concatenate([a, -a]), n_extra=1)
        if res.status != 0:
            return math.inf, None
        p = np.clip(np.asarray(res.x[:3], dtype=float), 0.0, None)
        return float(res.fun), p / p.sum()

    def extent(self) -> float:
        """The set's width: max over the three weights of (largest - smallest value in the
        set) [simplex units]; 0 for a point, 1 for the whole simplex; NaN if empty."""
        if not self.rows:
            return 1.0
        w = 0.0
        for k in range(3):
            c = np.zeros(3)
            c[k] = 1.0
            lo, hi = self._lp(c), self._lp(-c)
            if lo.status != 0 or hi.status != 0:
                return math.nan
            w = max(w, -float(hi.fun) - float(lo.fun))
        return w


def equivalent_step(x0, t0: float, q, u_obs: float | None, vehicle: VehicleParams, dt: float,
                    T: int, v_ref: float, s_ref0: float, ego0=None, *, keepout=None,
                    nv_lane=None) -> tuple | None:
    """One step's stationarity rows (G (T, 3), C_A' (T, n_A), first command on a bound) of
    :class:`EquivalentWeights` at the plan of weights ``q`` from x0 at t0; None if the model's
    plan misses ``u_obs`` (when given) by more than ``EQUIV_U_TOL`` or no side is feasible."""
    q = np.asarray(q, dtype=float).reshape(3)
    q = q / q.sum()
    best = None
    for Hs, fs, C, d in _first_input_parts(x0, t0, vehicle, dt, T, v_ref, s_ref0, ego0,
                                           keepout, nv_lane):
        H, f = np.tensordot(q, Hs, axes=1), q @ fs
        u, _ = _small_qp(H, f, C, d)
        if u is None:
            continue
        cost = 0.5 * u @ H @ u + f @ u
        if best is None or cost < best[0]:
            best = (cost, u, Hs, fs, C, d)
    if best is None:
        return None
    _, u, Hs, fs, C, d = best
    if u_obs is not None and abs(float(u[0]) - float(u_obs)) > EQUIV_U_TOL:
        return None
    G = np.column_stack([Hs[k] @ u + fs[k] for k in range(3)])
    act = np.flatnonzero(C @ u - d > -1e-7 * np.maximum(1.0, np.abs(d)))
    on_bound = bool(np.any(act < 3))   # rows 0..2: step 0's u_min and the two lines
    return G, C[act].T, on_bound


def equivalent_weights(states: np.ndarray, t: np.ndarray, q, vehicle: VehicleParams, dt: float,
                       v_ref: float, s_ref0: float, ego_states: np.ndarray | None = None, *,
                       T: int = 3, keepout: tuple[float, float] | None = None,
                       nv_lane: float | None = None) -> EquivalentWeights:
    """The weights that give the NV the same plans as weights ``q`` over a window of r + 1
    observed samples (r steps; ``impute_receding``'s model and arguments): the set a
    receding-horizon fit of this window cannot shrink, whatever its method.  Each step's
    observed command must be the first input of ``q``'s plan (to ``EQUIV_U_TOL``), else the
    step is left out."""
    states, t = _check_window(states, t, dt)
    m = _models(vehicle, dt)
    e = m.Ad_nv[2, 2]
    u_obs = (states[1:, 2] - e * states[:-1, 2]) / m.Bd_nv.ravel()[2]
    rows, skipped, on_bound = [], 0, 0
    for j in range(states.shape[0] - 1):
        st = equivalent_step(states[j], t[j], q, u_obs[j], vehicle, dt, T, v_ref, s_ref0,
                             None if ego_states is None else np.asarray(ego_states)[j],
                             keepout=keepout, nv_lane=nv_lane)
        if st is None:
            skipped += 1
            continue
        rows.append(st[:2])
        on_bound += st[2]
    return EquivalentWeights(tuple(rows), len(rows), skipped, on_bound)
