"""The neighbouring vehicle's own MPC: a QCQP with an elliptic keep-out (paper Section II-E).

This is the simulated "truth" NV.  Pure formulation: no Drake systems here; the LeafSystem in
:mod:`aimpc_drake.systems.nv_controller` owns ports and state and calls :meth:`NvQcqp.solve`.

Problem (horizon ``T``, sampling ``dt``, measured NV state ``x(0) = [s, v, a]`` at time ``t0``)::

    min_{u(0..T-1), x(1..T), sigma}
        sum_{i=1}^{T} q_s (s(i) - s_ref(t0 + i dt))^2 + q_v (v(i) - v_ref)^2 + q_a a(i)^2
        + w_slack * sum_i sigma(i)
    s.t. x(i+1) = Ad_nv x(i) + Bd_nv u(i)                       (exact ZOH dynamics)
         u(i) >= u_min,  u(i) <= m1 v(i) + b1,  u(i) <= m2 v(i) + b2     (i = 0..T-1)
         0 <= v(i) <= v_max                                       (i = 1..T)
         (s(i) - s_ego(i))^2 / a^2 + (l_nv - l_ego(i))^2 / b^2 + sigma(i) >= 1   (i = 1..T)
         s(i) - phi(i) <= s_lead(i) - (L + follow_gap)   (i = 1..T; only for a follower NV)

with ``s_ref(t) = s_ref0 + v_ref t`` (``t`` absolute time) and the ego projected at constant
speed and constant lateral rate from its observed state (the paper's ``g_projection``)::

    s_ego(i) = s_ego(0) + v_ego(0) i dt,   l_ego(i) = l_ego(0) + r_l(0) i dt.

A follower NV (K NVs; ``leader=True``) also keeps its centre ``L + follow_gap`` behind
its leader NV, projected at its current acceleration (stopping, never reversing), ``s_lead(i)
= s_lead(0) + v_lead(0) t_i + a_lead(0) t_i^2 / 2`` with ``t_i = i dt`` capped at the stop (a
constant-speed projection, as for the ego, let a follower 2 m/s faster than a leader braking at
2 m/s^2 come within 2.1 m; this one keeps 5.1 m, ``tests/formulations/test_nv_qcqp_leader.py``);
the rows are softened by ``phi(i) >= 0`` with the exact L1 penalty ``w_slack sum phi``
(zero whenever the rows can hold), so a start closer than the spacing is not infeasible.  With
``leader=False`` (K = 1, the first NV of a lane) the program is exactly the paper's.

``l`` is in lane units and ``l_nv`` is the NV's (constant) lane.  In the normal ("hard") solve the
slacks are fixed to 0 by their bounds; only if that fails is the keep-out softened
(``0 <= sigma``, exact L1 penalty ``w_slack = NvMpcParams.ego_slack_weight``).

Decisions written down once:

* **No regulariser.** Each of the maps u -> s(1..T), u -> v(1..T), u -> a(1..T) is lower
  triangular with a non-zero diagonal (the ZOH ``Bd_nv`` entries are all > 0), and the weights are
  >= 0 and sum to 1, so the cost is strictly convex in ``u`` for every admissible ``q``, including
  ``q_a = 0``.  The keep-out-free problem therefore has a unique solution; none is added.
* **Keep-out as fixed Drake ``QuadraticConstraint``s** ``d(i)^2/a^2 + w(i) + sigma(i) >= 1``, one
  per step, on auxiliary variables: the gap ``d(i) = s(i) - s_ego(i)`` (a linear equality whose
  right-hand side is updated) and the lateral term ``w(i) = (l_nv - l_ego(i))^2 / b^2`` (a
  variable fixed by bounds that are updated).  pydrake 1.51 exposes no bound update on a
  ``QuadraticConstraint``; this way no constraint is ever rebuilt and every per-call datum is a
  bound.  The constraint is normalised by ``a^2`` so its value is O(1).  When the projected ego
  is laterally outside the ellipse at step ``i`` (``w(i) >= 1``) the constraint holds for every
  ``d``: the problem is then a convex QP.
* **Two local minima.** The outside of the ellipse has two sides (NV passes ahead of / falls
  behind the ego); a local solver picks the side of its initial guess.  When the keep-out is
  relevant at some step, we solve from up to three guesses — the previous plan shifted by one step
  (warm start), full admissible acceleration, full braking — and keep the lowest-cost successful
  solution (objective including the slack penalty), i.e. the NV plays the best of its local
  optima.  Across calls this may switch sides only when the two sides' costs cross; the warm
  start is always among the candidates, so a side is kept while it stays the best.  Shortcut: a
  hard solution at which no keep-out binds minimises the convex problem without the keep-out (a
  lower bound), so it is global and the remaining guesses are skipped.  With the default axes
  (a = 12 m) and T = 3 (1.2 s) the NV's reachable positions span only ~4.5 m, so the hard problem
  rarely has both sides feasible; the sides matter mostly in the softened problem (ego
  already inside the ellipse), where a start exactly beside the ego is a stationary point of
  the penalty (d = 0) and only the accelerate/brake guesses leave it.
* **Failure discipline.** Never raises on bad data.  Non-finite inputs -> ``"fallback"``; hard
  solve fails from every guess -> soft keep-out -> ``"soft_keepout"``; that fails too ->
  ``"fallback"``: if the projected ego is ahead of the NV within the ellipse's semi-axis ``a`` and
  laterally inside it, the largest braking that keeps admissibility and does not drive the NV's
  speed below zero in one step; otherwise ``u = 0`` (track zero acceleration), clipped to the
  admissible interval.
  In the softened problem the L1 penalty (1e4 per unit of ellipse value) dominates the NV's own
  cost, so the NV then maximises its separation (hard braking or full acceleration).
* **Solver.** SNOPT by default, IPOPT as fallback (``select_solver``).  Measured on 400 random
  calls (q = (0, .5, .5)): SNOPT median 1.1 ms / p95 13 ms / max 66 ms per ``solve`` call, IPOPT
  (tol 1e-10) median 17 ms / p95 152 ms / max 241 ms, same statuses.  A hard solve that the
  primary reports infeasible is not retried with the fallback solver (it never helped in the
  benchmark and doubled the time of those calls); other failures are.
* **Exact QPs first** (``qp_first``, default on).  The hard problem without the keep-out is a
  strictly convex QP in u (three variables), which DAQP's active-set method solves exactly;
  when its optimum keeps out of the ellipse at every relevant step (and, for a follower,
  phi = 0 is optimal by the multipliers) it is the QCQP's global optimum (the QP is a
  relaxation) and is returned without SNOPT (:meth:`NvQcqp._qp_attempt`).  Where the keep-out
  binds, the hard feasible set is the union over one side of the ellipse per relevant step
  (s(i) at least a sqrt(1 - w(i)) behind or ahead of the projected ego, a linear row) of
  polytopes: the best of those 2^n exact QPs (n <= ``MAX_SIDE_STEPS`` relevant steps) is the
  hard problem's global optimum
  (:meth:`NvQcqp._sides_attempt`), and when every side is proven infeasible (one row's
  range over the plan box misses its bounds, the search's own one-row proof; a follower's soft
  follow rows left out) the soft problem follows directly.  SNOPT runs only where no side
  choice is proven (a follower's phi = 0 not optimal, a DAQP failure, an unproven
  infeasibility) and for the soft
  problem.  SNOPT's multi-start stops within its tolerances of these optima (plans up to
  ~2e-6 m/s^2 apart on the throughput benchmark's NV solves), so closed loops with and
  without the exact paths agree to about that, carried through the run as round-off is
  (docs/performance.md, "What is equal").
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgram,
    QuadraticConstraint,
    SnoptSolver,
    SolutionResult,
    SolverOptions,
)

import daqp

from ..models import DiscreteModels
from ..solvers.daqp_qp import row_range_misses, row_split
from ..params import NvMpcParams, VehicleParams
from ..following import follow_margin, lead_stop_time
from ..stopping import propagate, stop_command, stop_rows

STATUS_OPTIMAL = "optimal"
STATUS_SOFT_KEEPOUT = "soft_keepout"
STATUS_FALLBACK = "fallback"
STATUSES = (STATUS_OPTIMAL, STATUS_SOFT_KEEPOUT, STATUS_FALLBACK)

#: A step's keep-out counts as binding (``keepout_active``) when its ellipse value is below
#: ``1 + KEEPOUT_ACTIVE_TOL`` (dimensionless, normalised ellipse value).
KEEPOUT_ACTIVE_TOL = 1e-4
#: The exact side choice enumerates 2^n QPs for n relevant steps; above this many (a horizon
#: longer than the default T = 3) SNOPT's multi-start solves instead (16 QPs cost about
#: SNOPT's three starts).
MAX_SIDE_STEPS = 4
#: What the exact QP paths return for a hard problem proven infeasible.
INFEASIBLE = "infeasible"


class _QpRows(NamedTuple):
    """One call's keep-out-free QP in u (H = ``NvQcqp._qp_H``): gradient ``f`` and the row
    blocks ``bl <= A u <= bu`` (the fixed rows first, a follower's follow rows last, on the
    plan ``steps`` they belong to); ``free``: the plan's states under u = 0; ``stacked``: the
    row matrices stacked so far, per side steps (``_qp_solve``: the side choices of one call
    share their rows and differ in bounds only)."""
    f: np.ndarray
    A: list
    bl: list
    bu: list
    steps: np.ndarray
    free: np.ndarray
    x0: np.ndarray
    stacked: dict

    def without_follow(self) -> "_QpRows":
        if not self.steps.size:
            return self
        return self._replace(A=self.A[:-1], bl=self.bl[:-1], bu=self.bu[:-1],
                             steps=np.zeros(0, dtype=int), stacked={})
#: Feasibility tolerance used to accept a solver's answer (dimensionless / m / m/s^2).
_FEAS_TOL = 1e-6
#: A plan whose next state misses the exact follow condition by more than this [m] is replaced
#: by the safe stop (the solver's own row tolerance is far below it).
_FOLLOW_TOL = 1e-6


@dataclass(frozen=True)
class NvQcqpSolution:
    """One solve of the NV's QCQP.

    Attributes:
        u0: first control, the command applied now [m/s^2].
        u: planned controls u(0..T-1), shape (T,) [m/s^2].
        states: planned NV states x(0..T) = [s, v, a], shape (T+1, 3); x(0) is the measurement.
        status: one of ``"optimal"``, ``"soft_keepout"``, ``"fallback"``.
        solver: name of the solver that produced the answer (``"none"`` for the fallback).
        solve_time_s: wall time of the whole call (all attempts) [s].
        keepout_active: the keep-out binds (or is violated) at some step of the returned plan.
        detail: human-readable notes (attempts, slack, failure reasons).
        cost: NV objective of the returned plan (without slack penalty); NaN if undefined.
    """

    u0: float
    u: np.ndarray
    states: np.ndarray
    status: str
    solver: str
    solve_time_s: float
    keepout_active: bool
    detail: str
    cost: float = math.nan


def select_solver(name: str = "auto"):
    """Return ``(primary, fallback)`` Drake solvers for the QCQP.

    ``"auto"`` prefers SNOPT (faster on this problem, see the module docstring), falls back to
    IPOPT; ``"snopt"`` / ``"ipopt"`` force the primary and keep the other as fallback if available.
    """
    snopt, ipopt = SnoptSolver(), IpoptSolver()
    available = {"snopt": snopt if snopt.available() and snopt.enabled() else None,
                 "ipopt": ipopt if ipopt.available() and ipopt.enabled() else None}
    if name not in ("auto", "snopt", "ipopt"):
        raise ValueError(f"solver = {name!r}: allowed 'auto', 'snopt', 'ipopt'")
    order = ["snopt", "ipopt"] if name in ("auto", "snopt") else ["ipopt", "snopt"]
    solvers = [available[n] for n in order if available[n] is not None]
    if not solvers:
        raise ValueError("neither SNOPT nor IPOPT is available in this Drake build")
    if name != "auto" and available[name] is None:
        raise ValueError(f"solver {name!r} is not available in this Drake build")
    return solvers[0], (solvers[1] if len(solvers) > 1 else None)


class NvQcqp:
    """The NV's QCQP, built once; :meth:`solve` updates bounds and coefficients and solves.

    Args:
        vehicle: NV dynamics and admissibility.
        nv_params: horizon, ellipse axes, slack weight.
        v_ref: NV reference speed [m/s].
        q: the NV's weights (q_s, q_v, q_a) (``NvSpec.q``).
        s_ref0: NV reference position at t = 0 [m]; ``s_ref(t) = s_ref0 + v_ref t``.
        nv_lane: NV lane (lane units).
        solver: ``"auto"`` (SNOPT, IPOPT fallback), ``"snopt"`` or ``"ipopt"``.
        multi_start: if the keep-out is relevant, also try accelerate/brake initial guesses.
        qp_first: solve the keep-out-free QP exactly first (DAQP) and return its optimum when
            it is a proven optimum of the QCQP (see :meth:`_qp_attempt`); SNOPT otherwise.
        leader: the NV follows a leader NV (``solve(..., leader_state0=...)``), keeping
            ``vehicle.length_m + nv_params.follow_gap_m`` behind its projection.
    """

    def __init__(self, vehicle: VehicleParams, nv_params: NvMpcParams, v_ref: float,
                 s_ref0: float = 0.0, nv_lane: float = 1.0, *, q,
                 solver: str = "auto", multi_start: bool = True, leader: bool = False,
                 qp_first: bool = True) -> None:
        for name, value in (("v_ref", v_ref), ("s_ref0", s_ref0), ("nv_lane", nv_lane)):
            if not (isinstance(value, (int, float)) and math.isfinite(float(value))):
                raise ValueError(f"{name} = {value!r} must be a finite number")
        if v_ref < 0:
            raise ValueError(f"v_ref = {v_ref!r} must be >= 0 m/s")
        q = tuple(float(w) for w in q)
        if len(q) != 3 or not all(math.isfinite(w) and w >= 0 for w in q):
            raise ValueError(f"q = {q!r} must be three finite weights >= 0")
        self.vehicle = vehicle
        self.params = nv_params
        self.q = q
        self.v_ref = float(v_ref)
        self.s_ref0 = float(s_ref0)
        self.nv_lane = float(nv_lane)
        self.multi_start = multi_start
        self.leader = bool(leader)
        self.follow_spacing_m = vehicle.length_m + nv_params.follow_gap_m
        self._follow_rows(vehicle, nv_params)
        self._lead_proj = np.full((nv_params.T, self._follow_F.shape[0]), np.inf)  # rows' rhs
        self._lead_state = None  # this call's finite leader state, for the exact check
        self.T = nv_params.T
        self.dt = dt = nv_params.dt_s
        models = DiscreteModels.build(vehicle, dt)
        self.Ad = models.Ad_nv
        self.Bd = models.Bd_nv[:, 0]
        self._solver, self._fallback_solver = select_solver(solver)
        self._options = SolverOptions()
        self._options.SetOption(IpoptSolver().solver_id(), "print_level", 0)
        self._options.SetOption(IpoptSolver().solver_id(), "tol", 1e-10)
        self._options.SetOption(SnoptSolver().solver_id(), "Major optimality tolerance", 1e-9)
        self._options.SetOption(SnoptSolver().solver_id(), "Major feasibility tolerance", 1e-9)
        self._last_u: np.ndarray | None = None  # previous plan, for the built-in warm start
        self._ego_proj = None   # (ego state bytes, its projection): the last one asked for
        self._ego_lat = None    # `_lateral` of that ego
        self.qp_first = bool(qp_first)
        self._condense()
        self._build()

    # ----------------------------------------------------------------------------- build
    def _condense(self) -> None:
        """The plan's states as affine maps of u: x(i+1) = Phi[i] x(0) + G[i] u (i = 0..T-1),
        and the keep-out-free cost's Hessian in u, 2 sum_i G[i]' W G[i] (W = diag(q))."""
        T, Ad, Bd = self.T, self.Ad, self.Bd
        Phi, G = np.zeros((T, 3, 3)), np.zeros((T, 3, T))
        P = np.eye(3)
        for i in range(T):
            P = Ad @ P
            Phi[i] = P
            for j in range(i + 1):
                G[i][:, j] = np.linalg.matrix_power(Ad, i - j) @ Bd
        self._Phi, self._G = Phi, G
        W = np.diag(self.q)
        self._qp_H = np.ascontiguousarray(2.0 * sum(G[i].T @ W @ G[i] for i in range(T)))
        # The admissibility rows u(i) - m v(i) <= b (i >= 1) and the speed rows on v(1..T).
        veh, rows = self.vehicle, []
        for i in range(1, T):
            for m in (veh.m1_1_s, veh.m2_1_s):
                r = -m * G[i - 1][1]
                r[i] += 1.0
                rows.append(r)
        self._qp_adm = np.array(rows).reshape(-1, T)
        self._qp_vrows = G[:, 1, :]
        # The fixed rows (u(i) bounds, admissibility, speeds) stacked once; their bounds per call.
        self._qp_A0 = np.vstack([np.eye(T), self._qp_adm, self._qp_vrows])
        self._qp_adm_m = np.tile([veh.m1_1_s, veh.m2_1_s], T - 1)
        self._qp_adm_b = np.tile([veh.b1_m_s2, veh.b2_m_s2], T - 1)
        # Per-call pieces that depend on the object only: the steps' times after t0, the cost
        # weights, the constant parts of the fixed rows' bounds, the follow rows in u per
        # number of rows (F G[i], filled on first use).
        self._k_dt = np.arange(1, T + 1) * self.dt
        self._qp_Wd = np.array([self.q[0], self.q[1], self.q[2]])
        self._qp_bl_head = np.concatenate([np.full(T, veh.u_min_m_s2),
                                           np.full(self._qp_adm.shape[0], -np.inf)])
        self._qp_follow_A: dict[int, np.ndarray] = {}
        self._qp_ub_u = np.full(T, np.inf)
        self._qp_rows_last = None   # (x0, t0, s_ref0) key, leader rows, `_qp_rows`

    def _build(self) -> None:
        T, veh, p = self.T, self.vehicle, self.params
        prog = self.prog = MathematicalProgram()
        self.u_var = prog.NewContinuousVariables(T, "u")
        self.x_var = prog.NewContinuousVariables(T, 3, "x")      # x(1..T)
        self.sigma_var = prog.NewContinuousVariables(T, "sigma")
        Ad, Bd = self.Ad, self.Bd
        # Dynamics.  Step 0: x(1) - Bd u(0) = Ad x(0), right-hand side updated per call.
        A0 = np.hstack([np.eye(3), -Bd.reshape(3, 1)])
        self._dyn0 = prog.AddLinearEqualityConstraint(
            A0, np.zeros(3), np.concatenate([self.x_var[0], [self.u_var[0]]]))
        Ai = np.hstack([np.eye(3), -Ad, -Bd.reshape(3, 1)])
        for i in range(1, T):
            prog.AddLinearEqualityConstraint(
                Ai, np.zeros(3), np.concatenate([self.x_var[i], self.x_var[i - 1],
                                                 [self.u_var[i]]]))
        # Admissibility.  u(0) depends on the measured v(0): a box updated per call.
        self._u0_box = prog.AddBoundingBoxConstraint(veh.u_min_m_s2, np.inf, self.u_var[0])
        if T > 1:
            prog.AddBoundingBoxConstraint(veh.u_min_m_s2, np.inf, self.u_var[1:])
        for i in range(1, T):  # u(i) - m v(i) <= b, v(i) = x_var[i-1, 1]
            for m, b in ((veh.m1_1_s, veh.b1_m_s2), (veh.m2_1_s, veh.b2_m_s2)):
                prog.AddLinearConstraint(np.array([[1.0, -m]]), [-np.inf], [b],
                                         [self.u_var[i], self.x_var[i - 1, 1]])
        prog.AddBoundingBoxConstraint(0.0, veh.v_max_m_s, self.x_var[:, 1])
        # Cost: one quadratic on the stacked x(1..T), linear/constant terms updated per call.
        q_s, q_v, q_a = self.q
        self._xflat = self.x_var.reshape(-1)
        self._cost_Q = np.diag(np.tile(2.0 * np.array([q_s, q_v, q_a]), T))
        self._cost = prog.AddQuadraticCost(self._cost_Q, np.zeros(3 * T), 0.0, self._xflat,
                                           is_convex=True)
        prog.AddLinearCost(p.ego_slack_weight * np.ones(T), 0.0, self.sigma_var)
        self._sigma_box = prog.AddBoundingBoxConstraint(0.0, 0.0, self.sigma_var)
        # Keep-out, a FIXED quadratic constraint on auxiliary variables that carry the per-call
        # data through linear bounds (pydrake cannot update a QuadraticConstraint's bounds):
        #   d(i) = s(i) - s_ego(i)            (linear equality, right-hand side updated)
        #   w(i) = (l_nv - l_ego(i))^2 / b^2  (a variable fixed by its bounds, updated)
        #   d(i)^2 / a^2 + w(i) + sigma(i) >= 1.
        self.d_var = prog.NewContinuousVariables(T, "d")
        self.w_var = prog.NewContinuousVariables(T, "w")
        self._gap_eq = [prog.AddLinearEqualityConstraint(
            np.array([[1.0, -1.0]]), np.zeros(1), [self.d_var[i], self.x_var[i, 0]])
            for i in range(T)]
        self._w_box = prog.AddBoundingBoxConstraint(1.0, 1.0, self.w_var)
        a2 = p.ellipse_a_m ** 2
        ko_Q = np.diag([2.0 / a2, 0.0, 0.0])
        self._keepout = [
            prog.AddQuadraticConstraint(
                ko_Q, np.array([0.0, 1.0, 1.0]), 1.0, np.inf,
                [self.d_var[i], self.w_var[i], self.sigma_var[i]],
                QuadraticConstraint.HessianType.kPositiveSemidefinite)
            for i in range(T)]
        if self.leader:
            # Leader following, softened by one phi(i) >= 0 per step (exact L1 penalty):
            #   F [s(i), v(i), a(i)] - phi(i) <= rhs(i)   (rhs per call, +inf for unused rows).
            self.phi_var = prog.NewContinuousVariables(T, "phi")
            prog.AddBoundingBoxConstraint(0.0, np.inf, self.phi_var)
            prog.AddLinearCost(p.ego_slack_weight * np.ones(T), 0.0, self.phi_var)
            F = self._follow_F
            A = np.hstack([F, -np.ones((F.shape[0], 1))])
            self._follow = [prog.AddLinearConstraint(
                A, np.full(F.shape[0], -np.inf), np.full(F.shape[0], np.inf),
                np.concatenate([self.x_var[i], [self.phi_var[i]]])) for i in range(T)]
        self._nz = prog.num_vars()
        self._guess_idx = None  # decision-vector indices of the guess (first _initial_guess)

    def _follow_rows(self, veh: VehicleParams, p: NvMpcParams) -> None:
        """The follow rows' fixed coefficients F (on [s, v, a] of a plan step) and the parts of
        their right-hand sides that do not depend on the leader.

        Row 0: s <= B(t_i), the spacing behind the leader's lowest position (or, with
        ``follow_safe`` off, its projection at its current acceleration).  With
        ``follow_safe``: rows 1..J, the follower braking at u_min from step i (no clamp at
        v = 0) stays behind B at t_i + j dt; rows J+1..: its safe stop ends behind the leader's
        lowest rest position, through the planes of `stopping.stop_rows` (>= the exact stop
        distance).  Linear in the plan; the exact condition (I) of `aimpc_drake.following` is then
        checked on the plan's next state (`follow_margin`)."""
        rows, self._follow_tail, consts = [[1.0, 0.0, 0.0]], np.zeros(0), [0.0]
        self._n_planes = 0
        if p.follow_safe:
            tau, u = veh.tau_s, veh.u_min_m_s2
            a_hi = max(veh.b1_m_s2, veh.b2_m_s2)
            t_max = (veh.v_max_m_s + (a_hi - u) * tau) / -u       # any leader's stop time
            tail = p.dt_s * np.arange(1, int(np.ceil(t_max / p.dt_s)) + 1)
            e = 1.0 - np.exp(-tail / tau)
            c_a = tau * (tail - tau * e)
            rows += [[1.0, tj, ca] for tj, ca in zip(tail, c_a)]
            consts += list(u * (0.5 * tail**2) - u * c_a)
            C, f, _ = stop_rows(veh, p.dt_s)
            rows += [[1.0, cv, ca] for cv, ca in C]
            consts += list(f)
            self._follow_tail, self._n_planes = tail, len(f)
        self._follow_F = np.array(rows)
        self._follow_const = np.array(consts)
        # The times after a step's leader projection at which its rows read the leader's
        # lowest position, and t = inf (its rest position): `leader_projection`.
        self._lead_times = p.dt_s + np.concatenate([[0.0], self._follow_tail, [np.inf]])

    # ----------------------------------------------------------------------------- helpers
    def ego_projection(self, ego_state0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projected ego (s_ego(i), l_ego(i)) for i = 1..T at constant v and r_l."""
        e = np.asarray(ego_state0, dtype=float)
        key = e.tobytes()
        if self._ego_proj is not None and self._ego_proj[0] == key:
            return self._ego_proj[1]   # one solve asks for the same ego several times
        k = self._k_dt
        out = (e[0] + e[1] * k, e[3] + e[4] * k)
        for a in out:
            a.flags.writeable = False
        self._ego_proj = (key, out)
        self._ego_lat = None
        return out

    def _lateral(self, ego_state0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per step i = 1..T: the ellipse's lateral term w(i) = (l_nv - l_ego(i))^2 / b^2 of the
        projected ego, and whether the keep-out is relevant there (w(i) < 1); kept with the
        ego's projection (the checks of one solve ask for the same ego)."""
        _, l_e = self.ego_projection(ego_state0)
        if self._ego_lat is None:
            w = (self.nv_lane - l_e) ** 2 / self.params.ellipse_b_lanes ** 2
            rel = w < 1.0
            w.flags.writeable = False
            rel.flags.writeable = False
            self._ego_lat = (w, rel)
        return self._ego_lat

    def ellipse_values(self, s_nv: np.ndarray, ego_state0: np.ndarray) -> np.ndarray:
        """Normalised ellipse values (>= 1 outside) of NV positions s_nv(1..T)."""
        s_e, _ = self.ego_projection(ego_state0)
        return ((np.asarray(s_nv) - s_e) ** 2 / self.params.ellipse_a_m ** 2
                + self._lateral(ego_state0)[0])

    def cost(self, states: np.ndarray, t0: float, s_ref0: float | None = None) -> float:
        """NV objective of a planned trajectory ``states`` (T+1, 3) starting at time t0."""
        s_ref0 = self.s_ref0 if s_ref0 is None else s_ref0
        q_s, q_v, q_a = self.q
        t = t0 + self._k_dt
        x = np.asarray(states)[1:]
        return float(np.sum(q_s * (x[:, 0] - s_ref0 - self.v_ref * t) ** 2
                            + q_v * (x[:, 1] - self.v_ref) ** 2 + q_a * x[:, 2] ** 2))

    def rollout(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States x(0..T) under the controls u(0..T-1)."""
        xs = np.zeros((self.T + 1, 3))
        xs[0] = x0
        for i in range(self.T):
            xs[i + 1] = self.Ad @ xs[i] + self.Bd * u[i]
        return xs

    def _policy_guess(self, x0: np.ndarray, kind: str) -> np.ndarray:
        """Admissible open-loop guesses: full acceleration or full braking (speed kept >= 0)."""
        u, x = np.zeros(self.T), np.array(x0, dtype=float)
        for i in range(self.T):
            umax = self.vehicle.u_max(x[1])
            ui = umax if kind == "accelerate" else max(self.vehicle.u_min_m_s2, self._u_stop(x))
            u[i] = min(ui, umax)
            x = self.Ad @ x + self.Bd * u[i]
        return u

    def _u_stop(self, x: np.ndarray) -> float:
        """Command that brings the speed exactly to 0 after one step."""
        return float(-(self.Ad @ x)[1] / self.Bd[1])

    def _u_bounds(self, v0: float) -> tuple[float, float]:
        return self.vehicle.u_min_m_s2, self.vehicle.u_max(v0)

    # ----------------------------------------------------------------------------- update
    def _leader(self, leader_state0) -> np.ndarray | None:
        if not self.leader or leader_state0 is None:
            return None
        x = np.asarray(leader_state0, dtype=float).reshape(-1)
        return x if x.shape == (3,) and np.isfinite(x).all() else None

    def leader_projection(self, leader_state0) -> np.ndarray:
        """The follow rows' right-hand sides, shape (T, rows) (+inf without a leader or with a
        non-finite one); column 0 is the highest position s(i) allowed at step i."""
        R = self._follow_F.shape[0]
        x = self._leader(leader_state0)
        if x is None:
            return np.full((self.T, R), np.inf)
        k = np.arange(1, self.T + 1) * self.dt
        if not self.params.follow_safe:
            # The leader at its current acceleration, stopping rather than reversing.
            v, a = max(float(x[1]), 0.0), float(x[2])
            if a < 0:
                k = np.minimum(k, v / -a)
            return (x[0] + v * k + 0.5 * a * k**2 - self.follow_spacing_m)[:, None]
        # Step i's rows: the leader as projected at t_{i-1} (its current acceleration, at rest
        # once stopped; at i = 1 the observation itself) may brake at its limit from then on.
        # Only step 1's rows are needed for (I) at the next sample; the later ones keep the
        # plan one the follower could go on with if the leader behaves as projected.
        # Every step's lowest positions at the rows' times and at rest (t = inf, capped at the
        # stop) in one `propagate` over (steps, times): the element-wise operations of
        # `following.lead_lowest_positions` on the same numbers, step by step.
        times = self._lead_times
        nt = times.size - 1
        veh = self.vehicle
        u, tau = veh.u_min_m_s2, veh.tau_s
        s, v, a = float(x[0]), max(float(x[1]), 0.0), float(x[2])
        p0 = np.empty((3, self.T, 1))
        t_stop = np.empty((self.T, 1))
        for i in range(self.T):
            t0 = i * self.dt
            if a < 0:
                t0 = min(t0, v / -a)
            # The leader as projected at t0 [s, v, a], then as lead_lowest_positions reads it.
            s0, v0, a0 = (s + v * t0 + 0.5 * a * t0**2, v + a * t0,
                          a if (a >= 0 or t0 < v / -a) else 0.0)
            t_stop[i, 0] = lead_stop_time(v0, a0, u, tau)
            p0[:, i, 0] = s0, max(v0, 0.0), a0
        low = propagate(p0[0], p0[1], p0[2], u, np.minimum(times, t_stop), tau)[0]
        rhs = np.empty((self.T, R))
        rhs[:, :nt] = (low[:, :nt] - self.follow_spacing_m) - self._follow_const[:nt]
        rhs[:, nt:] = (low[:, nt:] - self.follow_spacing_m) - self._follow_const[nt:]
        return rhs

    def follow_violation(self, states: np.ndarray) -> float:
        """Sum over i = 1..T of the largest excess of a follow row [m] (0: the rows hold);
        uses this call's leader."""
        if not np.isfinite(self._lead_proj).any():   # no leader: no row can be exceeded
            return 0.0
        x = np.asarray(states)[1:]
        over = x @ self._follow_F.T - self._lead_proj
        over = np.where(np.isfinite(over), over, -np.inf).max(axis=1)
        return float(np.sum(np.maximum(over, 0.0)))

    def follow_margin(self, states: np.ndarray) -> float:
        """The exact condition (I) of :mod:`aimpc_drake.following` for the plan's next
        state against this call's leader [m] (>= 0: safe; +inf without a leader or with
        ``follow_safe`` off)."""
        if self._lead_state is None or not self.params.follow_safe:
            return np.inf
        return follow_margin(np.asarray(states)[1], self._lead_state, self.vehicle, self.dt,
                             self.follow_spacing_m, delay=self.dt)

    def _update(self, x0: np.ndarray, t0: float, ego_state0: np.ndarray, s_ref0: float) -> bool:
        """Write the per-call data into the program; return whether the keep-out is relevant."""
        T = self.T
        if self.leader:
            R = self._follow_F.shape[0]
            for i, binding in enumerate(self._follow):
                ub = np.full(R, np.inf)
                ub[: self._lead_proj.shape[1]] = self._lead_proj[i]
                binding.evaluator().set_bounds(np.full(R, -np.inf), ub)
        self._dyn0.evaluator().set_bounds(self.Ad @ x0, self.Ad @ x0)
        lo, hi = self._u_bounds(x0[1])
        self._u0_box.evaluator().set_bounds([lo], [hi])
        q_s, q_v, _ = self.q
        t = t0 + self._k_dt
        s_ref = s_ref0 + self.v_ref * t
        b = np.zeros((T, 3))
        b[:, 0] = -2.0 * q_s * s_ref
        b[:, 1] = -2.0 * q_v * self.v_ref
        c = float(np.sum(q_s * s_ref ** 2) + T * q_v * self.v_ref ** 2)
        self._cost.evaluator().UpdateCoefficients(self._cost_Q, b.reshape(-1), c, True)
        s_e, l_e = self.ego_projection(ego_state0)
        for i, binding in enumerate(self._gap_eq):
            binding.evaluator().set_bounds([-s_e[i]], [-s_e[i]])
        lateral, rel = self._lateral(ego_state0)
        # w >= 1 makes the keep-out trivially satisfied: the problem is then a convex QP.
        self._w_box.evaluator().set_bounds(lateral, lateral)
        relevant = bool(rel.any())
        return relevant

    def _initial_guess(self, x0: np.ndarray, u: np.ndarray, ego_state0: np.ndarray,
                       soft: bool) -> np.ndarray:
        xs = self.rollout(x0, u)
        if self._guess_idx is None:   # where each variable sits in the decision vector
            idx = self.prog.FindDecisionVariableIndices
            self._guess_idx = (idx(self.u_var), idx(self.x_var.reshape(-1)), idx(self.d_var),
                               idx(self.w_var), idx(self.sigma_var),
                               idx(self.phi_var) if self.leader else None)
        iu, ix, i_d, iw, isg, iphi = self._guess_idx
        z = np.zeros(self._nz)
        z[iu] = u[:self.T]
        z[ix] = xs[1:self.T + 1].reshape(-1)
        s_e, l_e = self.ego_projection(ego_state0)
        z[i_d] = xs[1:self.T + 1, 0] - s_e[:self.T]
        z[iw] = (self.nv_lane - l_e[:self.T]) ** 2 / self.params.ellipse_b_lanes ** 2
        if soft:
            ell = self.ellipse_values(xs[1:, 0], ego_state0)
            z[isg] = np.maximum(0.0, 1.0 - ell[:self.T])
        if self.leader:
            R = self._lead_proj.shape[1]
            over = xs[1:self.T + 1] @ self._follow_F[:R].T - self._lead_proj[:self.T]
            over = np.where(np.isfinite(over), over, -np.inf).max(axis=1)
            z[iphi] = np.maximum(0.0, over)
        return z

    # ----------------------------------------------------------------------------- solve
    def solve(self, x_nv0, t0: float, ego_state0, *, u_guess=None,
              s_ref0: float | None = None, leader_state0=None) -> NvQcqpSolution:
        """Solve the NV's QCQP from the measured state ``x_nv0 = [s, v, a]`` at time ``t0`` [s].

        Args:
            x_nv0: NV state [m, m/s, m/s^2].
            t0: absolute time of the measurement [s].
            ego_state0: observed ego state [s, v, a, l, r_l] (l in lane units).
            u_guess: warm start u(0..T-1); default the previous plan of this object shifted by
                one step (or zero acceleration on the first call).
            s_ref0: override of the reference origin (default ``self.s_ref0``).
            leader_state0: the leader NV's observed state [s, v, a] (``leader=True`` only;
                None or non-finite: no follow rows this call).

        Never raises on bad numbers: returns status ``"fallback"`` with a ``detail``.
        """
        start = time.perf_counter()
        try:
            x0 = np.asarray(x_nv0, dtype=float).reshape(-1)
            ego = np.asarray(ego_state0, dtype=float).reshape(-1)
            s_ref0 = self.s_ref0 if s_ref0 is None else float(s_ref0)
            t0 = float(t0)
            if x0.shape != (3,) or ego.shape != (5,):
                return self._fallback(x0, ego, start,
                                      f"bad sizes: x_nv0 {x0.shape}, ego_state0 {ego.shape}")
            if not (np.isfinite(x0).all() and np.isfinite(ego).all()
                    and math.isfinite(t0) and math.isfinite(s_ref0)):
                return self._fallback(x0, ego, start, "non-finite input (NaN/inf)")
            if u_guess is None:
                u_warm = (np.zeros(self.T) if self._last_u is None
                          else np.append(self._last_u[1:], self._last_u[-1]))
            else:
                u_warm = np.asarray(u_guess, dtype=float).reshape(-1)
                if u_warm.shape != (self.T,) or not np.isfinite(u_warm).all():
                    u_warm = np.zeros(self.T)
            self._lead_proj = self.leader_projection(leader_state0)
            self._lead_state = self._leader(leader_state0)
            # The exact QP first; the Drake program is written only when SNOPT is needed.
            qp = self._qp_attempt(x0, t0, ego, s_ref0) if self.qp_first else None
            # _qp_attempt's optimum binds the keep-out nowhere (it checked that).
            unbound_qp = qp is not None and qp is not INFEASIBLE
            if qp is None and self.qp_first:
                qp = self._sides_attempt(x0, t0, ego, s_ref0)
            hard_infeasible = qp is INFEASIBLE
            if hard_infeasible:
                qp = None
            if qp is None:
                relevant = self._update(x0, t0, ego, s_ref0)
                guesses = [("warm", u_warm)]
                if relevant and self.multi_start:
                    for kind in ("brake", "accelerate"):
                        g = self._policy_guess(x0, kind)
                        if all(np.max(np.abs(g - h)) > 1e-3 for _, h in guesses):
                            guesses.append((kind, g))
            else:
                guesses = [("qp", None)]
            notes = []
            for soft in (False, True):
                best = None
                if not soft and hard_infeasible:
                    notes.append("hard: every side of the keep-out proven infeasible")
                    continue
                if qp is not None:
                    best = (0.0,) + qp + ("qp",)
                else:
                    self._sigma_box.evaluator().set_bounds(
                        np.zeros(self.T), np.full(self.T, np.inf if soft else 0.0))
                for label, g in (guesses if best is None else ()):
                    cand = self._attempt(x0, t0, ego, s_ref0, g, soft)
                    if isinstance(cand, str):
                        notes.append(f"{'soft' if soft else 'hard'}/{label}: {cand}")
                        continue
                    # Rank by the solved objective: NV cost plus the slack penalty.
                    objective = cand[0] + self.params.ego_slack_weight * cand[4]
                    if best is None or objective < best[0] - 1e-9:
                        best = (objective,) + cand + (label,)
                    # A hard solution where no keep-out binds minimises the convex problem without
                    # the keep-out, a lower bound: it is the global optimum, stop searching.
                    if not soft and not np.any(self._binding(cand[2], ego)):
                        break
                if best is not None:
                    _, cost, u, states, solver_name, slack_sum, label = best
                    margin = self.follow_margin(states)
                    if margin < -_FOLLOW_TOL:
                        # The plan's next state could not stop behind a braking leader: the
                        # safe stop keeps (I) wherever it holds now (aimpc_drake.following).
                        return self._follow_stop(x0, start, f"plan's follow margin "
                                                 f"{margin:.3g} m; " + "; ".join(notes))
                    active = (False if label == "qp" and unbound_qp
                              else bool(self._binding(states, ego).any()))
                    self._last_u = u.copy()
                    notes.insert(0, f"{len(guesses)} guess(es), best '{label}'"
                                 + (f", slack sum {slack_sum:.3g}" if soft else ""))
                    return NvQcqpSolution(
                        float(u[0]), u, states,
                        STATUS_SOFT_KEEPOUT if soft else STATUS_OPTIMAL, solver_name,
                        time.perf_counter() - start, active, "; ".join(notes), cost)
            return self._fallback(x0, ego, start, "; ".join(notes))
        except Exception as exc:  # never raise mid-run
            x0 = np.full(3, np.nan) if 'x0' not in locals() else x0
            ego = np.full(5, np.nan) if 'ego' not in locals() else ego
            return self._fallback(x0, ego, start, f"exception: {type(exc).__name__}: {exc}")

    def set_weights(self, q) -> None:
        """Replace the NV's weights (q_s, q_v, q_a) (>= 0, finite) for the next solves; the
        program is not rebuilt (the cost's coefficients are set at every solve)."""
        q = tuple(float(w) for w in q)
        if len(q) != 3 or not all(math.isfinite(w) and w >= 0 for w in q):
            raise ValueError(f"q = {q!r} must be three finite weights >= 0")
        self.q = q
        self._cost_Q = np.diag(np.tile(2.0 * np.array(q), self.T))
        self._condense()

    def solve_softened(self, x_nv0, t0: float, ego_state0, s_ref0: float,
                       guesses=("brake", "accelerate")) -> NvQcqpSolution | None:
        """The softened stage of :meth:`solve` alone (``0 <= sigma``, the L1 penalty), from the
        open-loop guesses named (``"brake"``, ``"accelerate"``) and ranked as :meth:`solve`
        ranks them (NV cost plus the slack penalty): the command an NV whose hard problem is
        infeasible gives, for an observer that does not know the NV's previous plan (the
        warm start).  No leader rows, no fallback: None if no guess gives an answer.  The
        object's warm-start memory is not touched."""
        x0 = np.asarray(x_nv0, dtype=float).reshape(3)
        ego = np.asarray(ego_state0, dtype=float).reshape(5)
        self._lead_proj = self.leader_projection(None)
        self._lead_state = None
        self._update(x0, float(t0), ego, float(s_ref0))
        self._sigma_box.evaluator().set_bounds(np.zeros(self.T), np.full(self.T, np.inf))
        best = None
        try:
            for kind in guesses:
                cand = self._attempt(x0, float(t0), ego, float(s_ref0),
                                     self._policy_guess(x0, kind), True)
                if isinstance(cand, str):
                    continue
                objective = cand[0] + self.params.ego_slack_weight * cand[4]
                if best is None or objective < best[0] - 1e-9:
                    best = (objective,) + cand
        finally:
            self._sigma_box.evaluator().set_bounds(np.zeros(self.T), np.zeros(self.T))
        if best is None:
            return None
        _, cost, u, states, solver_name, slack_sum = best
        return NvQcqpSolution(float(u[0]), u, states, STATUS_SOFT_KEEPOUT, solver_name, 0.0,
                              bool(np.any(self._binding(states, ego))),
                              f"softened from {', '.join(guesses)}, slack sum {slack_sum:.3g}",
                              cost)

    def _attempt(self, x0, t0, ego, s_ref0, u_guess, soft):
        """One solve from one guess; returns (cost, u, states, solver, slack_sum) or a reason."""
        z0 = self._initial_guess(x0, u_guess, ego, soft)
        reasons = []
        for solver in (self._solver, self._fallback_solver):
            if solver is None:
                continue
            result = solver.Solve(self.prog, z0, self._options)
            name = result.get_solver_id().name()
            if not result.is_success():
                code = result.get_solution_result()
                reasons.append(f"{name} {code.name}")
                # A hard keep-out reported infeasible is not retried with the other solver: the
                # other guesses and the soft problem follow; retrying doubled the time of
                # infeasible calls without ever finding a feasible point in the benchmark.
                if not soft and code == SolutionResult.kInfeasibleConstraints:
                    break
                continue
            u = np.asarray(result.GetSolution(self.u_var), dtype=float)
            # Re-simulate: the plan is the exact rollout of u, checked independently.
            states = self.rollout(x0, u)
            why = self._check(states, u, ego, soft, result)
            if why:
                reasons.append(f"{name} accepted-check failed: {why}")
                continue
            slack = np.asarray(result.GetSolution(self.sigma_var)) if soft else np.zeros(self.T)
            # The follow rows' penalty counts like the keep-out's (same weight) in the ranking.
            return (self.cost(states, t0, s_ref0), u, states, name,
                    float(np.sum(slack)) + self.follow_violation(states))
        return ", ".join(reasons) if reasons else "no solver"

    def _qp_attempt(self, x0, t0, ego, s_ref0):
        """The hard problem's global optimum without SNOPT, when it can be proven; else None.

        Without the keep-out (and with the follow rows hard, phi = 0) the program is a strictly
        convex QP in u (see "No regulariser"), solved exactly by DAQP's active-set method.  Its
        optimum is the optimum of the QCQP when (a) it keeps out of the ellipse with the
        margin of ``KEEPOUT_ACTIVE_TOL`` at every relevant step (the QP is a relaxation of the
        QCQP, so its optimum, being feasible, is optimal: the "no keep-out binds" shortcut of
        the multi-start), and (b) for a follower, each step's follow-row multipliers sum to
        less than half the penalty weight on phi (the L1 penalty is then exact: phi = 0 is
        optimal).  Returns (cost, u, states, solver, slack_sum) like :meth:`_attempt`,
        ``INFEASIBLE`` when the QP's rows are proven infeasible (so is the QCQP's hard
        problem), or None."""
        rows = self._qp_rows(x0, t0, s_ref0)
        got = self._qp_solve(rows, None)
        if got is None or got is INFEASIBLE:   # a relaxation infeasible: so is the QCQP
            return got
        u, states = got
        ell = self.ellipse_values(states[1:, 0], ego)
        if self._binding(states, ego, ell).any() or self._check(states, u, ego, False, None,
                                                                  ell):
            return None
        return (self.cost(states, t0, s_ref0), u, states, "DAQP",
                self.follow_violation(states))

    def _qp_rows(self, x0, t0, s_ref0):
        """The keep-out-free QP in u of this call (:class:`_QpRows`); the exact QP and the side
        choices of one solve ask for the same one (kept for the same x0, t0, s_ref0 and this
        call's leader rows)."""
        key = (x0.tobytes(), t0, s_ref0)
        last = self._qp_rows_last
        if last is not None and last[0] == key and last[1] is self._lead_proj:
            return last[2]
        rows = self._qp_rows_new(x0, t0, s_ref0)
        self._qp_rows_last = (key, self._lead_proj, rows)
        return rows

    def _qp_rows_new(self, x0, t0, s_ref0):
        T, veh = self.T, self.vehicle
        free = np.einsum("ijk,k->ij", self._Phi, x0)             # x(1..T) under u = 0
        t = t0 + self._k_dt
        r = np.zeros((T, 3))
        r[:, 0] = s_ref0 + self.v_ref * t
        r[:, 1] = self.v_ref
        f = 2.0 * np.einsum("ijk,ij->k", self._G, (free - r) * self._qp_Wd)
        lo, hi = self._u_bounds(x0[1])
        vfree = free[:, 1]
        A = [self._qp_A0]
        bl = [np.concatenate([self._qp_bl_head, -vfree])]
        ub_u = self._qp_ub_u.copy()
        ub_u[0] = hi
        # u(i) <= b + m v(i) for both lines, i = 1..T-1 (v(i) = vfree(i-1) + the rows' part)
        bu = [np.concatenate([ub_u, self._qp_adm_b + self._qp_adm_m * np.repeat(vfree[:-1], 2),
                              veh.v_max_m_s - vfree])]
        steps = np.zeros(0, dtype=int)
        if np.isfinite(self._lead_proj).any():
            R = self._lead_proj.shape[1]
            F = self._follow_F[:R]
            rhs = self._lead_proj[:T] - free @ F.T                 # (T, R)
            fin = np.isfinite(rhs)
            frows = self._qp_follow_A.get(R)
            if frows is None:
                frows = self._qp_follow_A[R] = np.einsum("rk,ikj->irj", F, self._G)  # (T, R, T)
            A.append(frows[fin])
            bu_f = rhs[fin]
            bl.append(np.full(bu_f.size, -np.inf))
            bu.append(bu_f)
            steps = np.nonzero(fin)[0]
        return _QpRows(f, A, bl, bu, steps, free, x0, {})

    def _qp_solve(self, rows, sides):
        """DAQP on the QP of ``rows`` (:meth:`_qp_rows`) with the keep-out replaced by one side
        per relevant step (``sides``: (steps, lower, upper) rows on s(i), or None): (u, states)
        at its optimum; ``INFEASIBLE`` if the rows without a follower's (which the program keeps
        soft) are proven infeasible (:meth:`_row_range_infeasible`); None otherwise (DAQP's
        failure, an unproven infeasibility, phi = 0 not proven optimal)."""
        f, x0, steps, T = rows.f, rows.x0, rows.steps, self.T
        A, bl, bu = rows.A, list(rows.bl), list(rows.bu)
        n_follow = int(steps.size)
        key = None
        if sides is not None:   # before the follow rows, which stay last
            k, lo_s, hi_s = sides
            pos = len(A) - (1 if n_follow else 0)
            bl.insert(pos, lo_s)
            bu.insert(pos, hi_s)
            key = k.tobytes()
        stacked = rows.stacked.get(key)
        if stacked is None:
            if sides is not None:
                A = list(A)
                A.insert(pos, self._G[k, 0, :])
            stacked = rows.stacked[key] = np.ascontiguousarray(np.vstack(A))
        A = stacked
        bl, bu = np.concatenate(bl), np.concatenate(bu)
        # Bounds clipped to DAQP's finite range (np.minimum(np.maximum(.)): np.clip's values).
        x, _, exitflag, info = daqp.solve(self._qp_H, f, A,
                                          np.minimum(np.maximum(bu, -1e30), 1e30),
                                          np.minimum(np.maximum(bl, -1e30), 1e30),
                                          np.zeros(bu.size, dtype=np.int32))
        if exitflag not in (1, 2):
            if exitflag != -1:
                return None
            if n_follow:
                # The program keeps a follower's rows soft (phi): only the rows without them
                # prove the hard problem infeasible.
                return (INFEASIBLE if self._qp_solve(rows.without_follow(), sides) is INFEASIBLE
                        else None)
            return INFEASIBLE if self._row_range_infeasible(rows, key, A, bl, bu, x0) else None
        u = np.asarray(x, dtype=float).copy()
        if not np.isfinite(u).all():
            return None
        if n_follow:
            lam = np.abs(np.asarray(info["lam"], dtype=float)[bu.size - n_follow:])
            if np.any(np.bincount(steps, lam, minlength=T) >= 0.5 * self.params.ego_slack_weight):
                return None
        return u, self.rollout(x0, u)

    def _u_box(self, x0) -> tuple[np.ndarray, np.ndarray]:
        """A box that holds every admissible plan u: u >= u_min, u(0) <= its bound at the
        measured speed, u(i) <= the admissibility lines' largest value over [0, v_max] (the
        speed rows keep v(i) there)."""
        veh = self.vehicle
        top = min(max(b, m * veh.v_max_m_s + b)
                  for m, b in ((veh.m1_1_s, veh.b1_m_s2), (veh.m2_1_s, veh.b2_m_s2)))
        hi = np.full(self.T, top)
        hi[0] = self._u_bounds(x0[1])[1]
        return np.full(self.T, veh.u_min_m_s2), hi

    def _row_range_infeasible(self, rows, key, A, bl, bu, x0) -> bool:
        """Whether one row's range over the plan box (:meth:`_u_box`) misses its bounds
        (:func:`~aimpc_drake.solvers.daqp_qp.row_range_misses`, the search's own one-row
        proof): a Farkas certificate with one row.  On the throughput benchmark it proves every
        side choice DAQP reports infeasible."""
        box = rows.stacked.get("box")
        if box is None:
            box = rows.stacked["box"] = self._u_box(x0)
        # The split of the stacked rows ``A`` (``rows.stacked[key]``), kept with them: the
        # side choices of one call share it.
        split = rows.stacked.get(("split", key))
        if split is None:
            split = rows.stacked[("split", key)] = row_split(A)
        return bool(row_range_misses(split, bl, bu, box[0], box[1]).any())

    def _sides_attempt(self, x0, t0, ego, s_ref0):
        """The hard problem's global optimum when the keep-out binds, without SNOPT.

        At a relevant step i the keep-out (s(i) - s_ego(i))^2 / a^2 + w(i) >= 1 says that
        s(i) is at least r(i) = a sqrt(1 - w(i)) behind or ahead of the projected ego, and s(i)
        is affine in u.  So the hard feasible set is the union, over one side per relevant
        step, of polytopes; on each the program is a strictly convex QP (DAQP, exact), and the
        QCQP's global optimum is the best of their optima.  Returns (cost, u, states, solver,
        slack_sum) like :meth:`_attempt`; ``INFEASIBLE`` when every side choice is proven
        infeasible (:meth:`_row_range_infeasible`): the soft problem follows; None otherwise (a DAQP failure, or a follower's phi = 0 not proven
        optimal): SNOPT's multi-start and the soft problem follow."""
        s_e, _ = self.ego_projection(ego)
        p = self.params
        w = self._lateral(ego)[0]
        k = np.flatnonzero(w < 1.0)
        if k.size == 0 or k.size > MAX_SIDE_STEPS:
            return None
        rad = p.ellipse_a_m * np.sqrt(1.0 - w[k])
        rows = self._qp_rows(x0, t0, s_ref0)
        s_free = rows.free[k, 0]
        ahead_lo, behind_hi = s_e[k] + rad - s_free, s_e[k] - rad - s_free
        best, proven = None, True
        for pattern in itertools.product((0, 1), repeat=k.size):   # 1: NV ahead of the ego
            ahead = np.array(pattern, dtype=bool)
            lo_s = np.where(ahead, ahead_lo, -np.inf)
            hi_s = np.where(ahead, np.inf, behind_hi)
            got = self._qp_solve(rows, (k, lo_s, hi_s))
            if got is INFEASIBLE:
                continue
            if got is None:
                proven = False
                continue
            u, states = got
            if self._check(states, u, ego, False, None):
                continue
            cost = self.cost(states, t0, s_ref0)
            if best is None or cost < best[0] - 1e-12:
                best = (cost, u, states, "DAQP", self.follow_violation(states))
        if best is None and proven:
            return INFEASIBLE   # every side choice proven infeasible: the hard problem is
        return best

    def _binding(self, states: np.ndarray, ego: np.ndarray, ell=None) -> np.ndarray:
        """Per step: the keep-out is relevant laterally and binds (or is violated); ``ell``:
        the states' :meth:`ellipse_values` if the caller has them."""
        relevant = self._lateral(ego)[1]
        if ell is None:
            ell = self.ellipse_values(states[1:, 0], ego)
        return relevant & (ell < 1.0 + KEEPOUT_ACTIVE_TOL)

    def _check(self, states, u, ego, soft, result, ell=None) -> str:
        veh, tol = self.vehicle, 1e-5
        v = states[:-1, 1]
        u = np.asarray(u)
        if (u < veh.u_min_m_s2 - tol).any():
            return "u < u_min"
        if (u > veh.m1_1_s * v + veh.b1_m_s2 + tol).any() or (
                u > veh.m2_1_s * v + veh.b2_m_s2 + tol).any():
            return "admissibility"
        if (states[1:, 1] < -tol).any() or (states[1:, 1] > veh.v_max_m_s + tol).any():
            return "speed bounds"
        if not soft:
            rel = self._lateral(ego)[1]
            if ell is None:
                ell = self.ellipse_values(states[1:, 0], ego)
            if (rel & (ell < 1.0 - 1e-5)).any():
                return f"keep-out violated (min ellipse value {ell[rel].min():.6g})"
        return ""

    def _follow_stop(self, x0: np.ndarray, start: float, reason: str) -> NvQcqpSolution:
        """The safe stop (`stopping.stop_command` every step of the plan), status fallback."""
        u, x = np.zeros(self.T), np.array(x0, dtype=float)
        for i in range(self.T):
            u[i] = float(stop_command(max(x[1], 0.0), x[2], self.vehicle, self.dt))
            x = self.Ad @ x + self.Bd * u[i]
        self._last_u = None
        return NvQcqpSolution(float(u[0]), u, self.rollout(x0, u), STATUS_FALLBACK, "none",
                              time.perf_counter() - start, False,
                              f"fallback: follow stop u = {u[0]:.3g}; reason: {reason}")

    def _fallback(self, x0: np.ndarray, ego: np.ndarray, start: float,
                  reason: str) -> NvQcqpSolution:
        """Documented safe command when no QCQP answer is available."""
        veh, T = self.vehicle, self.T
        active = False
        if x0.shape == (3,) and np.all(np.isfinite(x0)):
            lo, hi = self._u_bounds(x0[1])
            hi = max(hi, lo)
            ego_ahead_close = False
            if ego.shape == (5,) and np.all(np.isfinite(ego)):
                s_e, l_e = self.ego_projection(ego)
                rel = (self.nv_lane - np.concatenate([[ego[3]], l_e])) ** 2 \
                    / self.params.ellipse_b_lanes ** 2 < 1.0
                gap = np.concatenate([[ego[0]], s_e]) - np.concatenate(
                    [[x0[0]], x0[0] + x0[1] * np.arange(1, T + 1) * self.dt])
                ego_ahead_close = bool(np.any(rel & (gap >= 0.0)
                                              & (gap <= self.params.ellipse_a_m)))
            # A follower whose constant-speed motion would pass its leader's allowed position.
            lead_close = bool(np.any(x0[0] + x0[1] * np.arange(1, T + 1) * self.dt
                                     > self._lead_proj[:, 0]))
            if self._lead_state is not None and self.params.follow_safe:
                u_keep = float(np.clip(0.0, lo, hi))
                keep = self.rollout(x0, np.full(T, u_keep))
                if lead_close or self.follow_margin(keep) < -_FOLLOW_TOL:
                    self._last_u = None
                    return self._follow_stop(x0, start, reason)
            if ego_ahead_close or lead_close:
                u_cmd = float(np.clip(max(veh.u_min_m_s2, self._u_stop(x0)), lo, hi))
                what = (f"brake u = {u_cmd:.3g} ("
                        + ("ego ahead and close" if ego_ahead_close else "leader close") + ")")
                active = True
            else:
                u_cmd = float(np.clip(0.0, lo, hi))
                what = f"zero-acceleration command u = {u_cmd:.3g}"
            u = np.full(T, u_cmd)
            states = self.rollout(x0, u)
        else:
            u_cmd = 0.0
            u = np.zeros(T)
            states = np.full((T + 1, 3), np.nan)
            what = "u = 0 (NV state unusable)"
        self._last_u = None
        return NvQcqpSolution(u_cmd, u, states, STATUS_FALLBACK, "none",
                              time.perf_counter() - start, active,
                              f"fallback: {what}; reason: {reason}")
