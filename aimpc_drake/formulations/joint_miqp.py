"""The ego's joint MIQP (paper eq. (1)): built once, updated every step.

Decision variables (in this order, which is also the order of ``prog.decision_variables()``):

===========  =============  ==========================================================
block        shape          meaning
===========  =============  ==========================================================
``xe``       (N+1, 5)       ego states [s, v, a, l, r_l], ``xe[0]`` fixed to the measurement
``ua``       (N,)           ego acceleration command [m/s^2]
``ul``       (N,)           ego lane command, binary: 0 = acceleration lane, 1 = NV's lane
``xn``       (N+1, 3)       NV states [s, v, a] (predicted; fixed by bounds in CV/CA modes);
                            K NVs: K such blocks
``un``       (N,)           NV acceleration command (joint mode only); K NVs: K blocks
``beta``     (N,)           ego-ahead indicator at step k+1 (paper's beta_l^NV); K NVs: one
                            block per NV in the ego's target lane
``mu``       (N,)           ego-in-NV-lane indicator at step k+1 (paper's mu_l)
``rho``      (N,)           "past the end of the acceleration lane" indicator at step k+1
===========  =============  ==========================================================

Constraints, with k = 1..N the predicted steps (all linear; binaries through big-M):

* dynamics of both cars (exact ZOH), initial states by bounds;
* paper eq. (3) exactly, with a per-step M_k:
  ``s_e - s_n - M_k beta - M_k mu >= (L + gap) - 2 M_k`` (ego ahead, binds for beta = mu = 1) and
  ``s_n - s_e + M_k beta - M_k mu >= (L + gap) - M_k`` (ego behind, binds for beta = 0, mu = 1);
  with ``ego_mpc.time_gap_s`` T > 0 the left sides also carry ``- T v_n`` (ahead: the NV
  follows) and ``- T v_e`` (behind: the ego follows), still linear; T = 0 is exactly the paper's;
* lane linkage (open in the paper): ``l - M^l_k mu <= l_in``, i.e. mu = 0 forces the ego's body to
  stay out of the NV's lane, l_in = 0.5 - (W/2)/lane_width;
* ramp end (open in the paper): ``s_e(k+1) - M^s_k rho_k <= s_end - L/2`` (one step ahead, so the
  bound holds between samples too; rho_0 is whether the ego is clear now) and
  ``l(k) - M^r_k rho_k >= l_clear - M^r_k``, l_clear = 0.5 + (W/2)/lane_width: the ego may pass
  the end of the acceleration lane only once its body is fully in the main lane;
* admissibility for both cars (paper eq. (4)): ``u >= u_min``, ``u <= m1 v + b1``, ``u <= m2 v + b2``;
  speeds ``0 <= v <= v_max``;
* lane-command discipline (a DEVIATION from the paper, which lets u_l be any integer at every
  step): the lane command may change at most once per horizon, in the direction away from the
  command currently applied (``0 <= ul[j+1] - ul[j] <= 1`` if the applied command is 0, the mirror
  if it is 1).  Taken literally, the MIQP chatters u_l = 0,1,1,0,1,... so that the second-order
  lateral model holds the ego on the lane line; with a single switch this is impossible;
* valid cuts that keep the optimum: ``beta_k <= mu_k`` and ``rho_k <= rho_{k+1}``;
* safety rows (proofs in docs/safety.md): the ramp-end **way out**
  ``s(k) + c_v,i v(k) + c_a,i a(k) + f_i - M rho_k <= s_end - margin`` (k = 1..way_out_steps, the
  planes of ``stopping.stop_rows`` over-estimate the safe stop's distance); the **lane band
  between samples** ``maps_i . [l, r_l, u_l](p) - M mu <= l_in`` at 8 sub-steps of both periods
  next to each step (so the spacing rows hold wherever the body is in the NV's lane), with the
  sampled spacing raised by ``max|a_e - a_n| dt^2 / 8``; and **no reversing** inside a period
  ``v(p) + tau phi_b a(p) + T_b u_a(p) >= 0`` (``norev_breakpoints``).

Cost: J_ego over k = 1..N (state terms at x(k), command terms at u(k-1)), the NV's J_NV(alpha) over
k = 1..N, J^Terminal = ``terminal_weight`` times the ego's state stage cost at x(N), a lane-command
change cost ``q_dul (ul[0] - ul_applied)^2`` (hysteresis across steps), and a regulariser
``NV_U_REG * un^2`` so that the NV's predicted command is unique when alpha_a = 0.

**K neighbours** (docs/deviations.md "Several neighbouring vehicles"): with K reference
speeds in ``nv_v_ref`` the program has one ``xn``/``un`` block per NV (in NV order,
contiguous), one ``beta`` block per NV of the ego's target lane (``in_lane``), the ego's one
``mu`` shared by those NVs, the sum of the NVs' costs, NV-NV spacing rows per leader/follower
pair (``nv_pairs``, joint mode) and, with a left-lane NV, rows keeping the ego's body out of
the left lane.  With one NV in lane 1 it is the paper's program above, row for row.

Big-M values are computed per step from reachable sets and updated every solve (tighter than one
global M, same optimum).  ``JointMiqp.update`` changes only bounds and coefficients; the program's
structure never changes after construction.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram

from .. import actuator_lag
from ..models import DiscreteModels, ego_continuous, lateral_path, zoh
from ..params import EgoMpcParams, RoadParams, VehicleParams
from ..road import lane_thresholds
from ..stopping import propagate, stop_rows
from .entry_rows import EntryRows, entry_periods, sequence_link

Mode = Literal["joint", "cv", "ca"]
NV_U_REG = 1e-3  # [1/(m/s^2)^2] keeps the NV's predicted command unique when alpha_a = 0
M_MARGIN_M = 2.0  # [m] added to reachable-set big-M values (samples vs continuous time)
ALPHA_SNAP = 1e-9  # NV weights below this fraction of their sum are set to exactly 0 (see update)
LANE_SUB = 8  # lane-band rows: l checked at 8 sub-steps per period (0.05 s) as well as at samples
NV_SPACING_SLACK_M = 1e-3  # [m] NV-NV rows ask this much less than the witness keeps (round-off)
NOREV_TANGENTS = 5  # no-reversing rows: tangents of the lag's convex term, 4 breakpoints/period
LATERAL_CACHE = 32  # lateral states whose rows an update keeps (the lane change's states recur)


def norev_breakpoints(tau: float, dt: float, n_tangents: int = NOREV_TANGENTS
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(phi_b, T_b) such that  v + a tau phi_b + u T_b >= 0  for every b (and v >= 0 at both
    ends of the period) implies  v(t) >= 0  on the whole period under a held command u.

    With phi(t) = 1 - exp(-t/tau), v(t) = v + a tau phi + u psi(phi), psi(phi) =
    -tau ln(1 - phi) - tau phi, convex with psi(0) = 0.  The tangents of psi at n points of
    [0, phi(dt)] (the first at 0) have a maximum PL <= psi that is piecewise linear with its
    kinks at the tangents' intersections phi_b.  For u >= 0, v(t) >= v + a tau phi + u PL(phi),
    a piecewise-linear function of phi whose minimum is at a kink or an end; for u < 0, v(t) is
    concave in phi (minimum at an end) and each row is implied by the ends.  So the rows are
    sufficient, and exact at the tangent points."""
    ph_end = 1.0 - np.exp(-dt / tau)
    pts = np.linspace(0.0, ph_end, n_tangents)
    psi = -tau * np.log1p(-pts) - tau * pts
    dpsi = tau * pts / (1.0 - pts)
    # Intersection of the tangents at pts[j] and pts[j+1].
    phb = (psi[1:] - dpsi[1:] * pts[1:] - psi[:-1] + dpsi[:-1] * pts[:-1]) / (dpsi[:-1] - dpsi[1:])
    tb = psi[:-1] + dpsi[:-1] * (phb - pts[:-1])
    return phb, tb


@dataclass(frozen=True)
class MiqpUpdate:
    """What one :meth:`JointMiqp.update` set: its inputs and the data derived from them that a
    structured solver needs (``aimpc_drake.solvers.merge_bnb``).  Frozen, arrays read-only.

    Per-NV fields have a leading NV axis (K = 1 included).  K1 is the number of NVs in the ego's target lane (lane 1), ``JointMiqp.in_lane``.

    Inputs: ``t0`` [s], ``x_ego`` (5), ``x_nv`` (K, 3), ``ul_applied`` (0/1), ``alpha`` (K, 3,
    after snapping tiny weights to 0; None unless mode "joint"), ``ego_s_ref0`` [m],
    ``nv_s_ref0`` (K) [m] (reference origins), ``spacing_m`` (the caller's per-step spacing,
    None for L + gap).
    Derived: ``nv_pred`` (K, N, 3) the fixed NV predictions (cv/ca; None for joint), ``d``
    (K1, N) the ego-NV spacing used per target-lane NV [m], ``side_link`` (K1, N-1) whether the
    side cannot flip between collision rows k and k+1, ``blocks_ok`` (all linked), ``ds_range``
    (lower, upper bounds of s_e - s_n per target-lane NV and step over the reachable sets, each
    (K1, N) [m]), ``clear0`` (ego already clear of the acceleration lane), ``reach`` (N+1, N)
    lateral positions per lane-command switch time, ``rho_lb`` (N) forced ramp binaries,
    ``ego_s_ref`` (N) / ``nv_s_ref`` (K, N) position references [m], ``mu_req`` (N+1, N) per
    lane sequence whether mu_k is needed, ``spacing_dip_m`` (K1) what d adds for the spacing
    between samples [m], ``nv_spacing`` (P, N) the NV-NV spacing of each leader/follower pair
    of ``JointMiqp.nv_pairs`` (joint mode) [m], ``lane_seq_ok`` (N+1) whether each lane
    sequence keeps the ego's body out of the left lane (None without a left-lane NV),
    ``entry`` (N+1, N) per lane sequence whether the body enters the band in period p,
    ``entry_E`` (J, 3) / ``entry_e0`` (J) the ego's lowest positions of the entry rows and
    ``entry_need`` (K1, N, J) which grid rows of each target-lane NV and period are on
    (:mod:`aimpc_drake.formulations.entry_rows`).
    """

    t0: float
    x_ego: np.ndarray
    x_nv: np.ndarray
    ul_applied: int
    alpha: np.ndarray | None
    ego_s_ref0: float
    nv_s_ref0: np.ndarray
    spacing_m: np.ndarray | None
    nv_pred: np.ndarray | None
    d: np.ndarray
    side_link: np.ndarray
    blocks_ok: bool
    ds_range: tuple[np.ndarray, np.ndarray]
    clear0: bool
    reach: np.ndarray
    rho_lb: np.ndarray
    ego_s_ref: np.ndarray
    nv_s_ref: np.ndarray | None = None
    mu_req: np.ndarray | None = None
    spacing_dip_m: np.ndarray | None = None
    nv_spacing: np.ndarray | None = None
    lane_seq_ok: np.ndarray | None = None
    entry: np.ndarray | None = None
    entry_E: np.ndarray | None = None
    entry_e0: np.ndarray | None = None
    entry_need: np.ndarray | None = None

    def __post_init__(self):
        for v in vars(self).values():   # the fields
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
            elif isinstance(v, tuple):
                for a in v:
                    if isinstance(a, np.ndarray):
                        a.setflags(write=False)

    def __deepcopy__(self, memo):
        # Frozen with read-only arrays: sharing is a copy.  Drake copies abstract state values
        # (here inside the step records a logger keeps in the Context) on every update.
        return self

    @property
    def K(self) -> int:
        """Number of NVs."""
        return int(self.x_nv.shape[0])

    def inputs(self) -> dict:
        """The keyword arguments of the :meth:`JointMiqp.update` call that made this record
        (re-solve the same instance elsewhere, e.g. in a benchmark)."""
        x_nv, alpha = np.array(self.x_nv), None if self.alpha is None else np.array(self.alpha)
        nv_s_ref0 = np.array(self.nv_s_ref0)
        return dict(t0=self.t0, x_ego=np.array(self.x_ego), x_nv=x_nv,
                    ul_applied=self.ul_applied, alpha=alpha,
                    ego_s_ref0=self.ego_s_ref0, nv_s_ref0=nv_s_ref0,
                    spacing_m=None if self.spacing_m is None else np.array(self.spacing_m))


@dataclass(frozen=True)
class Plan:
    """A solved MIQP, unpacked; the NV fields have a leading NV axis (``beta`` is 0 for NVs
    outside the ego's target lane)."""

    t0: float
    ego_states: np.ndarray   # (N+1, 5)
    ego_inputs: np.ndarray   # (N, 2) [u_a, u_l]
    nv_states: np.ndarray    # (K, N+1, 3)
    nv_inputs: np.ndarray    # (K, N)
    beta: np.ndarray         # (K, N)
    mu: np.ndarray           # (N,)
    rho: np.ndarray          # (N,)
    x: np.ndarray            # full decision vector (for warm starts)


REACH_SUB = 20  # sub-steps per period of the reachable-set sums


def _reachable_bounds(x0s: np.ndarray, dt: float, N: int, vehicle: VehicleParams,
                      t: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(s_lo, s_hi, v_lo, v_hi), each (n, N), for n cars starting at ``x0s`` (n, 3) = [s, v, a]
    under any admissible command (0 <= v <= v_max, acceleration between min(a0, u_min) and
    max(a0, u_max)): bounds on s(k), k = 1..N, and on the speed over period p = [t_p, t_p+1],
    p = 0..N-1 (v_hi increases and v_lo decreases in t, so their values at the period's end
    bound it inside).  Each row is one car's bounds alone (element-wise operations; the sums
    run along each row).  ``t``: the sub-step times ``(1..N REACH_SUB) h``."""
    sub = REACH_SUB
    h = dt / sub
    if t is None:
        t = np.arange(1, N * sub + 1) * h
    n = len(x0s)
    a0 = x0s[:, 2].tolist()
    # Rows 0..n-1 the highest, n..2n-1 the lowest acceleration of each car.
    acc = np.array([[max(a, vehicle.b1_m_s2, vehicle.b2_m_s2)] for a in a0]
                   + [[min(a, vehicle.u_min_m_s2)] for a in a0])
    vmax = vehicle.v_max_m_s
    v = (np.vstack([x0s[:, 1:2], x0s[:, 1:2]]) + acc * t).clip(0.0, vmax)
    # Right sums under-estimate for increasing v and over-estimate for decreasing v: widen by one
    # sub-step of the largest speed to keep the bounds valid.
    pad = vmax * h
    k = slice(sub - 1, None, sub)
    s = np.vstack([x0s[:, 0:1], x0s[:, 0:1]]) + np.cumsum(v, axis=1)[:, k] * h
    return s[n:] - pad, s[:n] + pad, v[n:, k], v[:n, k]


def _sparse_with_entries(A0: np.ndarray, rows, cols) -> tuple[sp.csc_matrix, np.ndarray]:
    """``A0`` as a CSC matrix whose pattern holds its nonzeros and the entries (rows, cols)
    (kept where ``A0`` is zero there), and the positions of those entries in its ``data``:
    writing ``data[pos]`` and handing the matrix to a binding's ``UpdateCoefficients`` gives
    the binding the same matrix as the dense form with those entries written, for a fraction
    of the dense conversion's cost (an explicit zero adds nothing to a product)."""
    A0 = np.asarray(A0, float)
    mark = A0 != 0
    mark[rows, cols] = True
    number = np.zeros(A0.shape)
    number[mark] = np.arange(1, int(mark.sum()) + 1)   # row-major numbering of the pattern
    S = sp.csc_matrix(number)
    perm = S.data.astype(int) - 1                        # CSC entry -> row-major number
    csc = sp.csc_matrix((A0[mark][perm], S.indices.copy(), S.indptr.copy()), shape=A0.shape)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    return csc, inv[number[rows, cols].astype(int) - 1]


MAX_NVS = 6  # NVs a program accepts (K = 1..4 studied, 6 accepted)


def _default_leaders(lanes: tuple[int, ...]) -> tuple[int, ...]:
    """Same-lane NVs listed leader first: each NV's leader is the previous NV of its lane."""
    last: dict[int, int] = {}
    out = []
    for i, ln in enumerate(lanes):
        out.append(last.get(ln, -1))
        last[ln] = i
    return tuple(out)


class JointMiqp:
    """The joint MIQP of one ego controller, built once.

    Parameters
    ----------
    vehicle, road, ego_mpc:
        Parameters (all cars share ``vehicle``).
    nv_v_ref:
        The K NVs' reference speeds as the ego assumes them [m/s], K = 1..6 (a float: K = 1);
        ``update`` takes ``x_nv`` (K, 3) and ``alpha`` (K, 3), plans have a leading NV axis.
    mode:
        ``"joint"``: the NVs are decision-making agents with costs J_NV(alpha_i) (aiMPC and the
        non-adaptive baseline); ``"cv"`` / ``"ca"``: each NV's future is fixed to a
        constant-velocity / constant-acceleration extrapolation of its current state
        (non-interactive baselines).
    nv_lanes:
        Each NV's lane, 1 (the right main lane, the ego's target) or 2 (the left
        lane, which the ego may not enter); default all 1.
    nv_leaders:
        Index of each NV's leader in its lane, or -1 (default: same-lane NVs are
        listed leader first).  In joint mode a follower keeps ``L + nv_follow_gap_m`` behind its
        leader in the prediction.
    nv_follow_gap_m:
        The NV-NV gap of the prediction [m] (default ``ego_mpc.gap_m``).
    """

    @classmethod
    def from_scenario(cls, scenario, mode: Mode = "joint", **kwargs) -> "JointMiqp":
        """The program of a :class:`~aimpc_drake.params.Scenario`: its ``vehicle``, ``road``,
        ``ego_mpc``, every NV's reference speed, lane and leader (``nvs``) and
        ``nv_mpc.follow_gap_m``; ``kwargs`` override any of them."""
        kwargs.setdefault("nv_lanes", tuple(n.lane for n in scenario.nvs))
        kwargs.setdefault("nv_leaders", scenario.nv_leaders())
        kwargs.setdefault("nv_follow_gap_m", scenario.nv_mpc.follow_gap_m)
        ego_mpc = kwargs.pop("ego_mpc", scenario.ego_mpc)
        return cls(scenario.vehicle, scenario.road, ego_mpc,
                   tuple(n.v_ref for n in scenario.nvs), mode, **kwargs)

    def __init__(self, vehicle: VehicleParams, road: RoadParams, ego_mpc: EgoMpcParams,
                 nv_v_ref, mode: Mode = "joint", *, nv_lanes=None, nv_leaders=None,
                 nv_follow_gap_m: float | None = None):
        if mode not in ("joint", "cv", "ca"):
            raise ValueError(f"mode = {mode!r}: allowed 'joint', 'cv', 'ca'")
        self.vehicle, self.road, self.p, self.mode = vehicle, road, ego_mpc, mode
        v_refs = np.atleast_1d(np.asarray(nv_v_ref, float))
        K = self.K = int(v_refs.size)
        if v_refs.ndim != 1 or not 1 <= K <= MAX_NVS or not np.all(np.isfinite(v_refs)):
            raise ValueError(f"nv_v_ref = {nv_v_ref!r}: need a finite speed or 1..{MAX_NVS} "
                             "finite speeds [m/s]")
        self.nv_v_ref = tuple(map(float, v_refs))
        self.nv_v_refs = v_refs
        lanes = (road.nv_lane,) * K if nv_lanes is None else tuple(nv_lanes)
        if len(lanes) != K or any(ln not in (1, 2) for ln in lanes):
            raise ValueError(f"nv_lanes = {nv_lanes!r}: need {K} lanes, each 1 (right) or 2 "
                             "(left)")
        self.nv_lanes = tuple(int(ln) for ln in lanes)
        leaders = _default_leaders(self.nv_lanes) if nv_leaders is None else tuple(
            int(j) for j in nv_leaders)
        if len(leaders) != K or any(
                j != -1 and not (0 <= j < K and j != i and self.nv_lanes[j] == self.nv_lanes[i])
                for i, j in enumerate(leaders)) or len({j for j in leaders if j >= 0}) != sum(
                j >= 0 for j in leaders):
            raise ValueError(f"nv_leaders = {nv_leaders!r}: need {K} indices, each -1 or "
                             "another NV of the same lane, no NV leading two")
        for i in range(K):  # no cycle: following leaders ends at -1
            j, seen = i, set()
            while j >= 0:
                if j in seen:
                    raise ValueError(f"nv_leaders = {nv_leaders!r}: a cycle")
                seen.add(j)
                j = leaders[j]
        self.nv_leaders = leaders
        #: (leader, follower) pairs whose spacing the joint prediction keeps.
        self.nv_pairs = tuple((j, i) for i, j in enumerate(leaders) if j >= 0)
        #: NVs in the ego's target lane (lane 1): each has ego-NV ahead/behind binaries.
        self.in_lane = tuple(i for i in range(K) if self.nv_lanes[i] == 1)
        self.K1 = len(self.in_lane)
        gap_nn = ego_mpc.gap_m if nv_follow_gap_m is None else float(nv_follow_gap_m)
        if not (np.isfinite(gap_nn) and gap_nn >= 0):
            raise ValueError(f"nv_follow_gap_m = {nv_follow_gap_m!r}: need a finite gap >= 0 m")
        self.d_nv = vehicle.length_m + gap_nn
        self.nv_u_reg = NV_U_REG
        self.N = N = ego_mpc.N
        self.dt = dt = ego_mpc.dt_s
        self.models = DiscreteModels.build(vehicle, dt)
        self.l_in, self.l_clear = lane_thresholds(vehicle, road)
        self.l_left = 1.0 + self.l_in  # the ego's body enters the left lane above this
        self.d_safe = vehicle.length_m + ego_mpc.gap_m
        # Speed-dependent spacing: the collision rows also carry -time_gap x the
        # follower's speed (0: exactly the paper's rows, same variables, same coefficients).
        self.time_gap = float(ego_mpc.time_gap_s)
        self.s_end = road.ramp_end_m - 0.5 * vehicle.length_m  # ego centre limit before the end
        # Ramp-end way out: planes over-estimating the safe stop's distance (aimpc_drake.stopping).
        self.stop_C, self.stop_f, _ = stop_rows(vehicle, dt)
        self.s_stop = self.s_end - ego_mpc.ramp_stop_margin_m
        # The actuator lag the controller assumes (aimpc_drake.actuator_lag): > 0 bounds the
        # first command per solve so that the lagged car keeps its way out (update(w_act=...)).
        self.actuator_lag = float(ego_mpc.actuator_lag_s)
        self._stop_ub_first = None  # per-plane bounds of the step-1 way-out rows, or None
        # Lateral response inside a period: l(t_p + i h) = lat_maps[i] @ [l, r_l, u_l](p).
        A, B = ego_continuous(vehicle)
        h = dt / LANE_SUB
        maps = []
        for i in range(LANE_SUB + 1):
            if i == 0:
                maps.append(np.array([1.0, 0.0, 0.0]))
                continue
            Ai, Bi = zoh(A[3:, 3:], B[3:, 1:], i * h)
            maps.append(np.array([Ai[0, 0], Ai[0, 1], Bi[0, 0]]))
        self.lat_maps = np.array(maps)  # (LANE_SUB + 1, 3)
        self._lat_last = None  # (key, result) of the last _lateral_states call
        self.norev_phi, self.norev_T = norev_breakpoints(vehicle.tau_s, dt)
        self.entry = EntryRows(vehicle, dt, ego_mpc.entry_response_s)  # entry rows (E)
        # Inside a period the bumper distance differs from the line between its sampled values
        # by at most max|a_e - a_n| dt^2 / 8: the spacing rows are tightened by that (see update).

        # Variables in the order of the module docstring; NV i's blocks are named "xn", "un"
        # for i = 0 (the paper's names) and "xn{i}", "un{i}" after; "beta" per target-lane NV.
        prog = self.prog = MathematicalProgram()
        self.xe = prog.NewContinuousVariables(N + 1, 5, "xe")
        self.ua = prog.NewContinuousVariables(N, "ua")
        self.ul = prog.NewBinaryVariables(N, "ul")
        sfx = lambda i: "" if i == 0 else str(i)  # noqa: E731
        self.xns = [prog.NewContinuousVariables(N + 1, 3, "xn" + sfx(i)) for i in range(K)]
        self.uns = ([prog.NewContinuousVariables(N, "un" + sfx(i)) for i in range(K)]
                    if mode == "joint" else None)
        self.betas = [prog.NewBinaryVariables(N, "beta" + sfx(j)) for j in range(self.K1)]
        self.mu = prog.NewBinaryVariables(N, "mu")
        self.rho = prog.NewBinaryVariables(N, "rho")
        self.num_vars = prog.num_vars()
        self._slices = self._make_slices()
        # The way-out rows' upper bounds without the first-command bound (stop_ub).
        ub = np.tile(self.s_stop - self.stop_f, N)
        ub[ego_mpc.way_out_steps * len(self.stop_f):] = np.inf
        self._stop_ub_base = ub
        self._build()
        self._init_update_buffers()

    # ------------------------------------------------------------------ structure
    def _make_slices(self) -> dict[str, slice]:
        """Contiguous blocks of the decision vector: "xe", "ua", "ul", "xn" (all NVs, NV i's
        (N+1, 3) block column-major after NV i-1's), "un" (K N, joint), "beta" (K1 N), "mu",
        "rho"; and per NV "xn{i}", "un{i}", per target-lane NV "beta{j}"."""
        N, K = self.N, self.K
        sizes = [("xe", 5 * (N + 1)), ("ua", N), ("ul", N), ("xn", 3 * (N + 1) * K)]
        if self.mode == "joint":
            sizes.append(("un", N * K))
        sizes += [("beta", N * self.K1), ("mu", N), ("rho", N)]
        out, i = {}, 0
        for name, n in sizes:
            out[name] = slice(i, i + n)
            i += n
        assert i == self.num_vars
        for name, width, count in (("xn", 3 * (N + 1), K), ("un", N, K), ("beta", N, self.K1)):
            if name in out:
                s0 = out[name].start
                for j in range(count):
                    out[f"{name}{j}"] = slice(s0 + j * width, s0 + (j + 1) * width)
        return out

    def nv_states_of(self, x: np.ndarray) -> np.ndarray:
        """The NVs' states in a decision vector: (K, N+1, 3)."""
        return np.asarray(x, float)[self._slices["xn"]].reshape(self.K, 3, self.N + 1
                                                                 ).transpose(0, 2, 1).copy()

    def set_nv_states(self, x: np.ndarray, xn: np.ndarray) -> None:
        """Write the NVs' states (K, N+1, 3) into a decision vector (in place)."""
        x[self._slices["xn"]] = np.asarray(xn, float).reshape(self.K, self.N + 1, 3
                                                               ).transpose(0, 2, 1).reshape(-1)

    def _build(self) -> None:
        prog, N, veh, p = self.prog, self.N, self.vehicle, self.p
        Ad, Bd, Adn, Bdn = self.models.Ad, self.models.Bd, self.models.Ad_nv, self.models.Bd_nv
        xe, ua, ul = self.xe, self.ua, self.ul
        K, xns, uns = self.K, self.xns, self.uns

        # Ego dynamics: x(k+1) - Ad x(k) - Bd [ua(k), ul(k)] = 0.
        Aeq = np.hstack([np.eye(5), -Ad, -Bd])
        for k in range(N):
            prog.AddLinearEqualityConstraint(
                Aeq, np.zeros(5), np.concatenate([xe[k + 1], xe[k], [ua[k], ul[k]]]))
        self.ego_x0 = prog.AddBoundingBoxConstraint(np.zeros(5), np.zeros(5), xe[0])

        # NVs: dynamics (joint) or fixed prediction (cv/ca), initial state by bounds.
        if self.mode == "joint":
            Aeq_n = np.hstack([np.eye(3), -Adn, -Bdn])
            for xn, un in zip(xns, uns):
                for k in range(N):
                    prog.AddLinearEqualityConstraint(
                        Aeq_n, np.zeros(3), np.concatenate([xn[k + 1], xn[k], [un[k]]]))
        self.nv_xs = [prog.AddBoundingBoxConstraint(
            np.full(3 * (N + 1), -np.inf), np.full(3 * (N + 1), np.inf), xn.reshape(-1))
            for xn in xns]
        self.nv_x = self.nv_xs[0]

        # Speeds within [0, v_max] at predicted steps.
        vmax = veh.v_max_m_s
        prog.AddBoundingBoxConstraint(np.zeros(N), np.full(N, vmax), xe[1:, 1])
        # Admissibility (paper eq. (4)): rows [u - m1 v <= b1, u - m2 v <= b2], u >= u_min.
        A_adm = np.array([[1.0, -veh.m1_1_s], [1.0, -veh.m2_1_s]])
        ub_adm = np.array([veh.b1_m_s2, veh.b2_m_s2])
        for k in range(N):
            prog.AddLinearConstraint(A_adm, np.full(2, -np.inf), ub_adm,
                                     np.array([ua[k], xe[k, 1]]))
        prog.AddBoundingBoxConstraint(np.full(N, veh.u_min_m_s2), np.full(N, np.inf), ua)
        if self.mode == "joint":
            self.nv_speeds = []
            for xn, un in zip(xns, uns):
                for k in range(N):
                    prog.AddLinearConstraint(A_adm, np.full(2, -np.inf), ub_adm,
                                             np.array([un[k], xn[k, 1]]))
                prog.AddBoundingBoxConstraint(np.full(N, veh.u_min_m_s2), np.full(N, np.inf),
                                              un)
                self.nv_speeds.append(prog.AddBoundingBoxConstraint(
                    np.zeros(N), np.full(N, vmax), xn[1:, 1]))
            self.nv_speed = self.nv_speeds[0]

        # Collision avoidance, paper eq. (3), per target-lane NV, per-step M (coefficients
        # updated each solve); the lane-occupancy binary mu is the ego's, shared by the NVs of
        # its target lane (they share the lane).
        se = xe[1:, 0]
        self.collisions = [prog.AddLinearConstraint(
            self._collision_A(np.ones(N)), np.zeros(2 * N), np.full(2 * N, np.inf),
            np.concatenate([se, xns[i][1:, 0], beta, self.mu]
                           + ([xe[1:, 1], xns[i][1:, 1]] if self.time_gap > 0 else [])))
            for i, beta in zip(self.in_lane, self.betas)]
        self.collision = self.collisions[0] if self.collisions else None
        # Entry rows (E), per target-lane NV: the body enters the band in period p ahead of it
        # only where it can stop behind the ego's lowest positions from step p (gate: beta
        # at step p+1 and the lane sequence's entry indicator; coefficients set per solve).
        J = self.entry.n_grid
        self._entry_vars = [np.concatenate(
            [xe[:-1, 0], xe[:-1, 1], xe[:-1, 2], xns[i][:-1, 0], xns[i][:-1, 1], xns[i][:-1, 2],
             beta, ul]) for i, beta in zip(self.in_lane, self.betas)]
        self.entry_rows = [prog.AddLinearConstraint(
            np.zeros((N * J, 8 * N)), np.full(N * J, -np.inf), np.full(N * J, np.inf), v)
            for v in self._entry_vars]
        # Whether each NV's entry rows hold a row now: an update that needs none leaves the
        # built (empty) form as it is instead of writing it again.
        self._entry_on = [False] * len(self.entry_rows)
        # NV-NV spacing in the joint prediction: s_leader(k) - s_follower(k) >= d_nn(k).
        self.nv_spacings = []
        if self.mode == "joint":
            I = np.eye(N)
            for j, i in self.nv_pairs:
                self.nv_spacings.append(prog.AddLinearConstraint(
                    np.hstack([I, -I]), np.full(N, self.d_nv), np.full(N, np.inf),
                    np.concatenate([xns[j][1:, 0], xns[i][1:, 0]])))

        # Lane linkage: l(k) - Ml_k mu_k <= l_in.
        self._lane_vars = np.concatenate([xe[1:, 3], self.mu])
        self.lane_link = prog.AddLinearConstraint(
            np.hstack([np.eye(N), -np.eye(N)]), np.full(N, -np.inf), np.full(N, self.l_in),
            self._lane_vars)
        # Ramp end: s(k+1) - Ms_k rho_k <= s_end (k = 0..N-1; rho_0 is the known "clear now")
        # and l(k) - Mr_k rho_k >= l_clear - Mr_k.  The position row looks one step ahead so the
        # bound also holds between samples: an ego not yet clear at step k must not pass the end
        # before step k+1 (s is non-decreasing), not just at the samples.
        self._ramp_s_vars = np.concatenate([se, self.rho[:-1]])
        self.ramp_s = prog.AddLinearConstraint(
            np.hstack([np.eye(N), np.zeros((N, N - 1))]), np.full(N, -np.inf),
            np.full(N, self.s_end), self._ramp_s_vars)
        self.ramp_l = prog.AddLinearConstraint(
            np.hstack([np.eye(N), -np.eye(N)]), np.full(N, -np.inf), np.full(N, np.inf),
            np.concatenate([xe[1:, 3], self.rho]))
        # Ramp-end way out: at every step k the ego is not clear of the ramp, the safe
        # stop from x(k) must end before s_stop: s(k) + c_v v(k) + c_a a(k) + f <= s_stop for
        # every plane (c_v, c_a, f) of stopping.stop_rows, unless rho_k (M set per solve).
        K = len(self.stop_f)
        self.n_stop = K
        A_stop = np.zeros((N * K, 4 * N))
        for k in range(N):
            for i in range(K):
                r = k * K + i
                A_stop[r, k] = 1.0
                A_stop[r, N + k] = self.stop_C[i, 0]
                A_stop[r, 2 * N + k] = self.stop_C[i, 1]
        self._stop_A0 = A_stop
        self._stop_vars = np.concatenate([se, xe[1:, 1], xe[1:, 2], self.rho])
        self.ramp_stop = prog.AddLinearConstraint(
            A_stop, np.full(N * K, -np.inf), self.stop_ub(), self._stop_vars)
        # Lane band between samples: mu_k = 0 forces l <= l_in on both periods next to step k
        # (8 sub-steps each), so that the spacing rows hold wherever the ego's body is in the
        # NV's lane, not only at the samples.  Row: maps[i] . [l, r_l, u_l](p) - M mu <= l_in.
        rows, gates = [], []
        for p_ in range(N):
            for i in range(LANE_SUB + 1):
                a = np.zeros(3 * N)
                a[p_], a[N + p_], a[2 * N + p_] = self.lat_maps[i]
                if i < LANE_SUB:           # gate: step p+1 (mu index p)
                    rows.append(a)
                    gates.append(p_)
                if i > 0 and p_ >= 1:      # gate: step p (mu index p-1)
                    rows.append(a.copy())
                    gates.append(p_ - 1)
        self._band_A0 = np.array(rows)
        self._band_gate = np.array(gates)
        self._band_vars = np.concatenate([xe[:N, 3], xe[:N, 4], ul, self.mu])
        self.lane_band = prog.AddLinearConstraint(
            self._band_A(np.ones(N)), np.full(len(rows), -np.inf),
            np.full(len(rows), self.l_in), self._band_vars)
        # No reversing inside a period (v >= 0 at the samples is a bound above):
        # v(p) + tau phi_b a(p) + T_b u_a(p) >= 0 (see norev_breakpoints).
        nb = len(self.norev_phi)
        A_nr = np.zeros((N * nb, 3 * N))
        for p_ in range(N):
            for b in range(nb):
                A_nr[p_ * nb + b, p_] = 1.0
                A_nr[p_ * nb + b, N + p_] = veh.tau_s * self.norev_phi[b]
                A_nr[p_ * nb + b, 2 * N + p_] = self.norev_T[b]
        self.no_reverse = prog.AddLinearConstraint(
            A_nr, np.zeros(N * nb), np.full(N * nb, np.inf),
            np.concatenate([xe[:N, 1], xe[:N, 2], ua]))
        # The left lane (with an NV in lane 2): the ego may not enter it, its body
        # stays below l_left = 1 + l_in at every sample and sub-step (no binaries: with the
        # binary lane command every lane sequence either keeps it or not).
        self.left_band = None
        if 2 in self.nv_lanes:
            A_lb = np.zeros((N * LANE_SUB, 3 * N))
            for p_ in range(N):
                for i in range(1, LANE_SUB + 1):
                    A_lb[p_ * LANE_SUB + i - 1, [p_, N + p_, 2 * N + p_]] = self.lat_maps[i]
            self.left_band = prog.AddLinearConstraint(
                A_lb, np.full(N * LANE_SUB, -np.inf), np.full(N * LANE_SUB, self.l_left),
                np.concatenate([xe[:N, 3], xe[:N, 4], ul]))
        # Lane-command discipline: lb <= ul[j+1] - ul[j] <= ub, (lb, ub) set from the applied one.
        D = np.zeros((N - 1, N))
        for j in range(N - 1):
            D[j, j], D[j, j + 1] = -1.0, 1.0
        self.lane_switch = (prog.AddLinearConstraint(D, np.zeros(N - 1), np.ones(N - 1), ul)
                            if N > 1 else None)
        # Valid cuts: beta_k <= mu_k, rho_k <= rho_{k+1}.
        for beta in self.betas:
            prog.AddLinearConstraint(np.hstack([np.eye(N), -np.eye(N)]), np.full(N, -np.inf),
                                     np.zeros(N), np.concatenate([beta, self.mu]))
        if N > 1:
            prog.AddLinearConstraint(-D, np.full(N - 1, -np.inf), np.zeros(N - 1), self.rho)
        # Binaries whose value is implied by the lane commands (set per solve through bounds).
        self.mu_bounds = prog.AddBoundingBoxConstraint(np.zeros(N), np.ones(N), self.mu)
        self.rho_bounds = prog.AddBoundingBoxConstraint(np.zeros(N), np.ones(N), self.rho)

        # Costs. Ego: state terms at k = 1..N (terminal weight at N), command terms at k = 0..N-1.
        w = np.ones(N)
        w[-1] += p.terminal_weight
        self._ego_w = w
        ego_vars = np.concatenate([xe[1:, 0], xe[1:, 1], xe[1:, 2], xe[1:, 3], ua])
        diag = np.concatenate([p.q_s * w, p.q_v * w, p.q_a * w, p.q_l * w, np.full(N, p.q_ua)])
        self._ego_diag = diag
        self.ego_cost = prog.AddQuadraticCost(2 * np.diag(diag), np.zeros(5 * N), 0.0, ego_vars,
                                              is_convex=True)
        self.lane_change_cost = prog.AddLinearCost(np.zeros(1), 0.0, ul[:1])
        if self.mode == "joint":  # one J_NV(alpha_i) per NV
            self.nv_costs = [prog.AddQuadraticCost(
                np.eye(4 * N), np.zeros(4 * N), 0.0,
                np.concatenate([xn[1:, 0], xn[1:, 1], xn[1:, 2], un]), is_convex=True)
                for xn, un in zip(xns, uns)]
            self.nv_cost = self.nv_costs[0]

    def _init_update_buffers(self) -> None:
        """What ``update`` writes into the program but that does not depend on its inputs:
        the coefficient matrices with their fixed entries (each update writes only its big-M
        entries, at the indices kept here, and hands the matrix to Drake, which copies it),
        the constant bound vectors, the ego's cost Hessian, the lane-command sequences of
        ``_lateral_states`` and each binding's evaluator.  Each array is built by the same
        expression ``update`` would use, so the program receives the same values bit for
        bit.  The big-M rows' matrices are CSC matrices (:func:`_sparse_with_entries`):
        Drake copies a sparse matrix several times faster than it converts a dense one, and
        the binding holds the same nonzeros.  The cost Hessians are stored column-major,
        Eigen's order, so that the bindings read them without a transposing copy.  None of
        these arrays goes into a :class:`MiqpUpdate`."""
        N, p = self.N, self.p
        inf = np.inf
        ro = []   # constant arrays: read-only

        def colmajor(A):
            A = np.asfortranarray(A)
            return A, A.reshape(-1, order="F")

        self._steps_dt = self.dt * np.arange(1, N + 1)
        # The target-lane NVs' rows of a per-NV array: a slice where they are contiguous.
        tl = self.in_lane
        self._in_lane_rows = (slice(tl[0], tl[-1] + 1) if tl and tl == tuple(
            range(tl[0], tl[-1] + 1)) else list(tl))
        self._reach_t = np.arange(1, N * REACH_SUB + 1) * (self.dt / REACH_SUB)
        # NV initial states / fixed predictions: rows 1..N of the joint mode stay infinite.
        self._nvx_lb, self._nvx_ub = np.full((N + 1, 3), -inf), np.full((N + 1, 3), inf)
        self._d_safe_N = np.full(N, self.d_safe)
        self._inf_N, self._ninf_N, self._inf_2N = np.full(N, inf), np.full(N, -inf), \
            np.full(2 * N, inf)
        ro += [self._d_safe_N, self._inf_N, self._ninf_N, self._inf_2N]
        # The big-M rows' matrices as CSC (_sparse_with_entries); ``*_pos``: where their big-M
        # entries sit in ``data``.  Collision rows (_collision_A): the M-diagonals of the beta
        # and mu blocks.
        k = np.arange(N)
        self._coll_A, self._coll_pos = _sparse_with_entries(
            self._collision_A(np.zeros(N)), np.concatenate([k, k, N + k, N + k]),
            np.concatenate([2 * N + k, 3 * N + k, 2 * N + k, 3 * N + k]))
        # Lane linkage [I, -diag(Ml)] and ramp position/lateral rows [I, -shift], [I, -diag(Mr)].
        link = np.hstack([np.eye(N), -np.diag(np.zeros(N))])
        self._link_A, self._link_pos = _sparse_with_entries(link, k, N + k)
        self._link_ub = np.full(N, self.l_in)
        self._ramp_l_A, self._ramp_l_pos = _sparse_with_entries(link, k, N + k)
        self._ramp_s_A, self._ramp_s_pos = _sparse_with_entries(
            np.hstack([np.eye(N), -np.zeros((N, N - 1))]), np.arange(1, N), N + np.arange(N - 1))
        self._ramp_s_ub = np.full(N, self.s_end)
        # Lane band (_band_A): the gate column of every row.
        nb = len(self._band_gate)
        self._band_A_buf, self._band_pos = _sparse_with_entries(
            self._band_A(np.zeros(N)), np.arange(nb), 3 * N + self._band_gate)
        self._band_lb, self._band_ub = np.full(nb, -inf), np.full(nb, self.l_in)
        # Way-out rows: the rho column of every row.
        Ks = self.n_stop
        self._stop_A, self._stop_pos = _sparse_with_entries(
            self._stop_A0, np.arange(N * Ks), 3 * N + np.repeat(np.arange(N), Ks))
        self._stop_lb = np.full(N * Ks, -inf)
        ro += [self._link_ub, self._band_lb, self._band_ub, self._stop_lb]
        # Lane-command discipline bounds per applied command.
        self._switch_bounds = {0: (np.full(N - 1, 0.0), np.full(N - 1, 1.0)),
                               1: (np.full(N - 1, -1.0), np.full(N - 1, 0.0))}
        ro += [a for pair in self._switch_bounds.values() for a in pair]
        self._ones_N = np.ones(N)
        ro.append(self._ones_N)
        # Ego cost: fixed Hessian; the reference with its fixed speed and lane parts.
        self._ego_Q = np.asfortranarray(2 * np.diag(self._ego_diag))
        self._ego_ref = np.concatenate([np.zeros(N), np.full(N, p.v_ref_m_s), np.zeros(N),
                                        np.full(N, p.l_ref), np.zeros(N)])
        ro.append(self._ego_Q)
        if self.mode == "joint":   # NV costs: 2 diag(w_n), written on the diagonal
            self._nv_Q, self._nv_Q_mem = colmajor(np.zeros((4 * N, 4 * N)))
            self._nv_w = np.concatenate([np.zeros(3 * N), np.full(N, NV_U_REG)])
            self._nv_ref = [np.concatenate([np.zeros(N), np.full(N, v), np.zeros(N),
                                            np.zeros(N)]) for v in self.nv_v_refs]
        # Lateral roll-outs: the sequences' commands and their input terms per applied command.
        Bd = self.models.Bd[3:, 1]
        self._lat_AdT = self.models.Ad[3:, 3:].T
        self._lat_U, self._lat_UB = {}, {}
        for ul in (0, 1):
            U = np.where(np.arange(N)[None, :] >= np.arange(N + 1)[:, None],
                         float(1 - ul), float(ul))
            self._lat_U[ul] = U
            self._lat_UB[ul] = U[:, :, None] * Bd
            ro += [U, self._lat_UB[ul]]
        self._fine_in = np.empty((N + 1, N, 3))
        self._lat_rows = OrderedDict()   # _lateral_rows: the LATERAL_CACHE last used states
        self._shift_index = None   # shifted_guess's gather, built at its first call
        self._lat_written = None   # the lateral rows the program's lateral bindings hold
        self._ego_b_written = False   # the ego cost's fixed linear terms written (update)
        for a in ro:
            a.flags.writeable = False
        # Evaluators (a binding's evaluator is fixed; asking for it costs a wrapper call).
        one = ("ego_x0", "lane_link", "lane_band", "mu_bounds", "ramp_s", "ramp_stop",
               "ramp_l", "rho_bounds", "lane_switch", "lane_change_cost", "ego_cost")
        ev = {n: getattr(self, n).evaluator() for n in one if getattr(self, n) is not None}
        for n in ("nv_xs", "collisions", "nv_spacings", "nv_costs"):
            ev[n] = [b.evaluator() for b in getattr(self, n, ())]
        self._ev = ev

    def clear_before_end(self, s: float, v: float, a: float, l: float, r: float, lane: float,
                         u: float, horizon_s: float = 6.0) -> bool:
        """Whether the ego, holding lane command ``lane`` and acceleration command ``u``, is
        fully in the main lane (l >= l_clear) before its centre passes ``s_end`` (exact models
        on a 0.05 s grid, speed floored at 0; False if not clear within ``horizon_s``)."""
        h = 0.05
        n = int(round(horizon_s / h))
        lat = lateral_path(self.vehicle, l, r, lane, h, n)
        pos = propagate(s, v, a, u, h * np.arange(1, n + 1), self.vehicle.tau_s)[0]
        past = np.flatnonzero(pos > self.s_end)
        clear = np.flatnonzero(lat >= self.l_clear)
        # At each instant the end is checked first: clear only strictly before passing it.
        return bool(clear.size) and (not past.size or clear[0] < past[0])

    def stop_ub(self) -> np.ndarray:
        """Upper bounds of the way-out rows: s_stop - f at steps 1..way_out_steps, inf after."""
        ub = self._stop_ub_base.copy()
        if self._stop_ub_first is not None:   # the lagged car's first-command bound
            ub[:self.n_stop] = np.minimum(ub[:self.n_stop], self._stop_ub_first)
        return ub

    def _first_command_rows(self, x_ego: np.ndarray, w_act: float | None) -> None:
        """With ``actuator_lag`` > 0 and the actuator's output ``w_act``: the step-1 way-out
        rows' bounds that admit exactly the first commands u0 <= u* of
        :func:`actuator_lag.first_command_bound` (the lagged car's stop after u0 ends before
        s_stop); the row of plane i at step 1 is s + c_v v + c_a a, increasing in u0 for the
        fixed x(0), so its value at u* is that bound.  None (the model's rows) otherwise."""
        self._stop_ub_first = None
        if self.actuator_lag == 0.0 or w_act is None or x_ego[3] >= self.l_clear:
            return
        veh, dt = self.vehicle, self.dt
        s, v, a = (float(x) for x in x_ego[:3])
        u_star = actuator_lag.first_command_bound(s, v, a, float(w_act), self.s_stop, veh,
                                                  dt, self.actuator_lag)
        if u_star >= veh.u_max(max(v, 0.0)):
            return
        u = veh.u_min_m_s2 if not math.isfinite(u_star) else u_star
        s1, v1, a1 = propagate(s, v, a, u, dt, veh.tau_s)
        lhs = s1 + self.stop_C[:, 0] * v1 + self.stop_C[:, 1] * a1
        if not math.isfinite(u_star):
            lhs = lhs - 1.0   # no admissible first command keeps the way out: rho_1 or nothing
        self._stop_ub_first = lhs

    def _band_A(self, M: np.ndarray) -> np.ndarray:
        A = np.hstack([self._band_A0, np.zeros((len(self._band_gate), self.N))])
        A[np.arange(len(self._band_gate)), 3 * self.N + self._band_gate] = -M[self._band_gate]
        return A

    def _lateral_states(self, lat0: np.ndarray, ul_applied: int):
        """[l, r_l] at steps 0..N for every admissible lane-command sequence, shape
        (N+1, N+1, 2), and the commands, shape (N+1, N): row j switches away from
        ``ul_applied`` at step j (row N: never).  All sequences are rolled out at once; the last
        result is kept (``update`` asks twice for the same state)."""
        key = (np.asarray(lat0, float).tobytes(), int(ul_applied))
        if self._lat_last is not None and self._lat_last[0] == key:
            return self._lat_last[1]
        N, AdT = self.N, self._lat_AdT
        U, UB = self._lat_U[key[1]], self._lat_UB[key[1]]   # UB[:, k] = U[:, k, None] * Bd
        X = np.empty((N + 1, N + 1, 2))
        X[:, 0] = np.asarray(lat0, float)
        step = np.empty((N + 1, 2))
        for k in range(N):
            np.add(np.matmul(X[:, k], AdT, out=step), UB[:, k], out=X[:, k + 1])
        self._lat_last = (key, (X, U))
        return X, U

    def lateral_fine(self, lat0: np.ndarray, ul_applied: int) -> np.ndarray:
        """l at the sub-steps of every period for every admissible lane-command sequence:
        shape (N+1, N, LANE_SUB+1), [j, p, i] = l(t_p + i dt / LANE_SUB) if the command switches
        at step j (row N: never)."""
        X, U = self._lateral_states(lat0, ul_applied)
        Z = self._fine_in   # [l, r_l, u_l] per sequence and period (scratch)
        Z[:, :, :2] = X[:, :-1]
        Z[:, :, 2] = U
        return Z @ self.lat_maps.T

    def _collision_A(self, M: np.ndarray) -> np.ndarray:
        """Rows over [s_e, s_n, beta, mu] (and [v_e, v_n] with a time gap T): ahead
        s_e - s_n - T v_n - M beta - M mu >= d - 2M, behind s_n - s_e - T v_e + M beta - M mu
        >= d - M (the follower is the NV when the ego is ahead, the ego when behind)."""
        N = self.N
        I, DM = np.eye(N), np.diag(M)
        ahead = [I, -I, -DM, -DM]
        behind = [-I, I, DM, -DM]
        if self.time_gap > 0:
            Z, TI = np.zeros((N, N)), self.time_gap * np.eye(N)
            ahead += [Z, -TI]
            behind += [-TI, Z]
        return np.vstack([np.hstack(ahead), np.hstack(behind)])

    # ------------------------------------------------------------------ per-step update
    def lateral_reach(self, lat0: np.ndarray, ul_applied: int) -> np.ndarray:
        """l(k), k = 1..N, for every admissible lane-command sequence: shape (N+1, N).

        Row j: the command switches (away from ``ul_applied``) at step j; row N: never."""
        return self._lateral_states(lat0, ul_applied)[0][:, 1:, 0].copy()

    def _lateral_rows(self, lat0: np.ndarray, ul_applied: int) -> dict:
        """What an update derives from the ego's lateral state [l, r_l] and the applied lane
        command alone (read-only arrays): ``reach`` (lateral_reach), ``mu_req`` (N+1, N) per
        lane sequence whether mu_k is needed, ``mu_lb`` mu's forced lower bounds, ``entry``
        the sequences' entry periods, ``lane_seq_ok`` (with a left-lane NV), the big-M
        entries of the lane linkage (``neg_Ml``), lane band (``neg_Mb_rows``) and ramp
        lateral rows (``neg_Mr``, lower bounds ``ramp_l_lb``) and rho's upper bounds
        ``rho_ub``.  The lane change's states recur (every change from the same state follows
        the same lateral path, and the ego waits at l = r_l = 0): the last LATERAL_CACHE
        states' results are kept."""
        lat0 = np.asarray(lat0, float)
        key = (lat0.tobytes(), int(ul_applied))
        hit = self._lat_rows.get(key)
        if hit is not None:
            self._lat_rows.move_to_end(key)
            return hit
        # Lateral reach: exact l(k) range over all admissible lane-command sequences.
        reach = self.lateral_reach(lat0, ul_applied)
        l_min, l_max = reach.min(axis=0), reach.max(axis=0)
        # Between samples: mu_k is needed wherever l > l_in anywhere on the periods next to
        # step k (mu_req per sequence: what the structured search propagates).
        fine = self.lateral_fine(lat0, ul_applied)
        l_top = fine.max(axis=2)                      # (N+1, N): largest l per period
        touch = l_top > self.l_in                     # period p enters the band
        mu_req = touch.copy()
        mu_req[:, :-1] |= touch[:, 1:]
        # Largest l per period over sequences (max is exact: the same values as a maximum over
        # both axes at once, up to the sign of a zero, which "- l_in" then "+ 0.05" removes).
        per_period = l_top.max(axis=0)
        near = per_period.copy()
        near[:-1] = np.maximum(near[:-1], per_period[1:])
        Mb = np.maximum(near - self.l_in, 0.0) + 0.05
        Mr = np.maximum(self.l_clear - l_min, 0.0) + 0.05
        out = {
            "reach": reach,
            "neg_Ml": -(np.maximum(l_max - self.l_in, 0.0) + 0.05),
            "neg_Mb_rows": -Mb[self._band_gate],
            "mu_req": mu_req,
            "mu_lb": mu_req.all(axis=0).astype(float),   # forced where every sequence needs it
            "entry": entry_periods(touch, bool(lat0[0] > self.l_in)),
            "neg_Mr": -Mr,
            "ramp_l_lb": self.l_clear - Mr,
            "rho_ub": (l_max >= self.l_clear - 1e-9).astype(float),
        }
        if self.left_band is not None:  # which lane sequences stay out of the left lane
            out["lane_seq_ok"] = l_top.max(axis=1) <= self.l_left
        for a in out.values():
            a.setflags(write=False)
        self._lat_rows[key] = out
        if len(self._lat_rows) > LATERAL_CACHE:
            self._lat_rows.popitem(last=False)
        return out

    def _nv_inputs(self, x_nv, alpha, nv_s_ref0):
        """The per-NV inputs of an update in the K-NV shapes: (K, 3), (K, 3) or None, (K,)."""
        K = self.K
        X = np.asarray(x_nv, float)
        want = (K, 3)
        if X.shape != want:
            raise ValueError(f"x_nv shape {X.shape}: need {want} (s, v, a per NV)")
        X = X.reshape(K, 3)
        A = None
        if alpha is not None:
            A = np.asarray(alpha, float)
            if A.shape != want:
                raise ValueError(f"alpha shape {A.shape}: need {want} (three weights per NV)")
            A = A.reshape(K, 3)
        R = np.asarray(nv_s_ref0, float)
        if R.ndim == 0:
            R = np.full(K, float(R))
        if R.shape != (K,) or not np.isfinite(R).all():
            raise ValueError(f"nv_s_ref0 = {nv_s_ref0!r}: need a finite position or {K} [m]")
        return X, A, R

    def update(self, t0: float, x_ego: np.ndarray, x_nv: np.ndarray, ul_applied: int,
               alpha: np.ndarray | None = None, ego_s_ref0: float = 0.0,
               nv_s_ref0=0.0, spacing_m: np.ndarray | None = None,
               w_act: float | None = None) -> MiqpUpdate:
        """Set the initial states, references, NV weights and big-M values for one solve;
        returns what was set (:class:`MiqpUpdate`; hand it to a structured solver).

        ``x_nv`` (K, 3) [s, v, a per NV], ``alpha`` (K, 3) or None (1/3 each), ``nv_s_ref0``
        (K,) [m] or one value for all.  ``spacing_m`` (N,) replaces the centre-to-centre spacing L + gap of
        eq. (3) per step for every target-lane NV (the ego controller's softened fallback); each
        value must lie in [L, L + gap], so the bodies still never overlap.
        ``MiqpUpdate.side_link[j, k]`` says whether the side (ahead / behind) of target-lane NV
        j provably cannot flip between collision rows k and k+1,
        d_k + d_k+1 > (largest relative speed in that period) dt (``blocks_ok``: all of them);
        the structured branch-and-bound branches on linked steps together."""
        N, dt, p, veh, K = self.N, self.dt, self.p, self.vehicle, self.K
        x_ego = np.asarray(x_ego, float)
        X, alpha_in, R0 = self._nv_inputs(x_nv, alpha, nv_s_ref0)
        if not (np.isfinite(x_ego).all() and np.isfinite(X).all()):
            raise ValueError(f"non-finite state: ego {x_ego}, NV {x_nv}")
        ul_applied = int(round(ul_applied))
        if ul_applied not in (0, 1):
            raise ValueError(f"applied lane command {ul_applied}: allowed 0 or 1")
        tk = t0 + self._steps_dt
        ev = self._ev
        ev["ego_x0"].set_bounds(x_ego, x_ego)
        self._first_command_rows(x_ego, w_act)

        # NV predictions (cv/ca) or initial states (joint); reachable positions and speeds of
        # the NVs (joint) and the ego in one pass (row 0: the ego).
        joint = self.mode == "joint"
        reach_rows = _reachable_bounds(np.vstack([x_ego[None, :3], X]) if joint
                                       else x_ego[None, :3], dt, N, veh, self._reach_t)
        s_lo_e, s_hi_e, v_lo_e, v_hi_e = (b[0] for b in reach_rows)
        if joint:
            s_lo_n, s_hi_n, v_lo_n, v_hi_n = (b[1:] for b in reach_rows)
        else:
            s_lo_n, s_hi_n, v_lo_n, v_hi_n = (np.empty((K, N)) for _ in range(4))
        pred = np.empty((K, N, 3)) if not joint else None
        lb, ub = self._nvx_lb, self._nvx_ub   # Drake copies them
        for i in range(K):
            lb[0] = ub[0] = X[i]
            if not joint:
                pred[i] = self.extrapolate(X[i], self.mode)
                lb[1:] = ub[1:] = pred[i]
                s_lo_n[i] = s_hi_n[i] = pred[i][:, 0]
                v_pred = np.concatenate([[X[i, 1]], pred[i][:, 1]])
                v_lo_n[i] = np.minimum(v_pred[:-1], v_pred[1:])
                v_hi_n[i] = np.maximum(v_pred[:-1], v_pred[1:])
            ev["nv_xs"][i].set_bounds(lb.reshape(-1), ub.reshape(-1))
        last = {"t0": float(t0), "x_ego": x_ego.copy(), "x_nv": X.copy(),
                "ul_applied": ul_applied, "alpha": None, "ego_s_ref0": float(ego_s_ref0),
                "nv_s_ref0": R0.copy(),
                "spacing_m": None if spacing_m is None else np.array(spacing_m, float),
                "nv_pred": pred}

        # Spacing per step: L + gap, or the caller's softened values in [L, L + gap].
        if spacing_m is None:
            d0 = self._d_safe_N
        else:
            d0 = np.asarray(spacing_m, float)
            L = veh.length_m
            if (d0.shape != (N,) or not np.all(np.isfinite(d0))
                    or np.any(d0 < L - 1e-12) or np.any(d0 > self.d_safe + 1e-12)):
                raise ValueError(f"spacing_m = {d0}: need {N} values in [L, L + gap] = "
                                 f"[{L}, {self.d_safe}] m")
        # Continuous time: inside a period the bumper distance is at least the smaller
        # of its sampled values minus max|a_e - a_n| dt^2 / 8 (its second derivative is
        # a_e - a_n), so the sampled spacing is raised by that; both samples of every period the
        # ego's body spends in the NV's lane carry a spacing row (the lane-band rows).
        a_hi = max(veh.b1_m_s2, veh.b2_m_s2)
        ae_lo, ae_hi = min(x_ego[2], veh.u_min_m_s2), max(x_ego[2], a_hi)
        K1 = self.K1
        # All target-lane NVs at once (element-wise, the same operations per NV and step).
        tl = self._in_lane_rows
        dips = np.array([max(ae_hi - min(X[i, 2], veh.u_min_m_s2),
                             max(X[i, 2], a_hi) - ae_lo) * dt * dt / 8.0 for i in self.in_lane])
        d_all = d0 + dips[:, None]
        s_lo_t, s_hi_t, v_lo_t, v_hi_t = s_lo_n[tl], s_hi_n[tl], v_lo_n[tl], v_hi_n[tl]
        # Big-M for eq. (3): M_k >= d_k + max |s_e - s_n| over the reachable sets.
        ds_max = np.maximum(np.abs(s_hi_e - s_lo_t), np.abs(s_lo_e - s_hi_t))
        Mc = d_all + ds_max + M_MARGIN_M
        if self.time_gap > 0:
            # The rows stay slack off their side for any follower speed the sets allow.
            Mc = Mc + self.time_gap * np.maximum(v_hi_e, v_hi_t)
        self.M_collision = Mc
        for j in range(K1):
            M, d = Mc[j], d_all[j]
            negM = -M
            self._coll_A.data[self._coll_pos] = np.concatenate([negM, negM, M, negM])
            ev["collisions"][j].UpdateCoefficients(
                self._coll_A, np.concatenate([d - 2 * M, d - M]), self._inf_2N)
        # side_link[k]: the side cannot flip between collision rows k and k+1 (steps k+1,
        # k+2: period k+1; the structured search then branches on both steps at once).
        v_rel = np.minimum(np.maximum(v_hi_e - v_lo_t, v_hi_t - v_lo_e), veh.v_max_m_s)
        links = d_all[:, :-1] + d_all[:, 1:] > v_rel[:, 1:] * dt
        ds_lo, ds_hi = s_lo_e - s_hi_t, s_hi_e - s_lo_t
        last.update(d=d_all, spacing_dip_m=dips, side_link=links,
                    blocks_ok=bool(links.all()), ds_range=(ds_lo, ds_hi))
        # NV-NV spacing (joint prediction): L + follow gap, lowered where even the witness of
        # `nv_witness` (followers braking, heads coasting: admissible for every NV) keeps less,
        # so that these rows never make the NVs' part of the program infeasible.
        if self.mode == "joint" and self.nv_pairs:
            wit = self.nv_witness(X)
            nn = np.empty((len(self.nv_pairs), N))
            for q, (j, i) in enumerate(self.nv_pairs):
                nn[q] = np.minimum(self.d_nv, wit[j] - wit[i] - NV_SPACING_SLACK_M)
                ev["nv_spacings"][q].set_bounds(nn[q], self._inf_N)
            last["nv_spacing"] = nn

        # The lateral rows: lane linkage, lane band between samples, mu and the ramp's
        # lateral rows, from the lateral roll-outs (_lateral_rows).
        lat = self._lateral_rows(x_ego[3:5], ul_applied)
        # The bindings written from the lateral rows and the applied lane command alone hold
        # them already when the last update wrote the same (cached) rows: they are written only
        # when those change (no other code writes these bindings).
        lat_new = lat is not self._lat_written
        if lat_new:
            self._link_A.data[self._link_pos] = lat["neg_Ml"]
            ev["lane_link"].UpdateCoefficients(self._link_A, self._ninf_N, self._link_ub)
            self._band_A_buf.data[self._band_pos] = lat["neg_Mb_rows"]
            ev["lane_band"].UpdateCoefficients(self._band_A_buf, self._band_lb, self._band_ub)
            ev["mu_bounds"].set_bounds(lat["mu_lb"], self._ones_N)
        if self.left_band is not None:
            last["lane_seq_ok"] = lat["lane_seq_ok"].copy()
        last["mu_req"] = lat["mu_req"].copy()
        last.update(self._update_entry(x_ego, X, lat["entry"], ul_applied, pred, v_hi_n, s_hi_n,
                                       a_hi, ds_hi >= d_all, last.get("lane_seq_ok"),
                                       (s_lo_e, v_lo_e)))
        Ms = np.maximum(s_hi_e - self.s_end, 0.0) + M_MARGIN_M
        clear0 = bool(x_ego[3] >= self.l_clear)
        self._ramp_s_A.data[self._ramp_s_pos] = -Ms[1:]
        ub_ramp = self._ramp_s_ub
        ub_ramp[0] = np.inf if clear0 else self.s_end
        ev["ramp_s"].UpdateCoefficients(self._ramp_s_A, self._ninf_N, ub_ramp)
        last["clear0"] = clear0
        # Way-out rows: M_k bounds the left side over the reachable set (coefficients >= 0).
        C, f = self.stop_C, self.stop_f
        lhs_hi = s_hi_e + (C[:, 0][None, :] * v_hi_e[:, None] + C[:, 1][None, :] * ae_hi
                           + f[None, :]).max(axis=1)
        Mst = np.maximum(lhs_hi - self.s_stop, 0.0) + M_MARGIN_M
        if self._stop_ub_first is not None:   # the lowered step-1 bounds need a larger M
            Mst[0] += float(np.max(self.s_stop - self.stop_f - self._stop_ub_first))
        self._stop_A.data[self._stop_pos] = -np.repeat(Mst, self.n_stop)
        ev["ramp_stop"].UpdateCoefficients(self._stop_A, self._stop_lb, self.stop_ub())
        if lat_new:
            self._ramp_l_A.data[self._ramp_l_pos] = lat["neg_Mr"]
            ev["ramp_l"].UpdateCoefficients(self._ramp_l_A, lat["ramp_l_lb"], self._inf_N)
        # rho_k = 1 is forced where the ego surely is past the end; = 0 where it cannot be clear.
        rho_lb = (s_lo_e > self.s_end + 1e-9).astype(float)
        ev["rho_bounds"].set_bounds(rho_lb, np.maximum(lat["rho_ub"], rho_lb))
        last.update(reach=lat["reach"].copy(), rho_lb=rho_lb)

        if lat_new:   # (the rows' key holds the applied lane command)
            if self.lane_switch is not None:
                ev["lane_switch"].set_bounds(*self._switch_bounds[ul_applied])
            # (ul0 - p)^2 = (1 - 2p) ul0 + p for binary ul0.
            ev["lane_change_cost"].UpdateCoefficients(
                np.array([p.q_dul * (1 - 2 * ul_applied)]), p.q_dul * ul_applied)
            self._lat_written = lat

        # Ego references: s_ref(t) = s_ref0 + v_ref t, v_ref, l_ref.
        s_ref = ego_s_ref0 + p.v_ref_m_s * tk
        ref = self._ego_ref
        ref[:N] = s_ref
        diag = self._ego_diag
        b, c = -2 * diag * ref, float(np.sum(diag * ref**2))
        if self._ego_b_written:   # only the position terms move (the Hessian is fixed)
            cost = ev["ego_cost"]
            for i, b_i in enumerate(b[:N].tolist()):
                cost.update_linear_coefficient_entry(i, b_i)
            cost.update_constant_term(c)
        else:
            ev["ego_cost"].UpdateCoefficients(self._ego_Q, b, c, is_convex=True)
            self._ego_b_written = True
        last["ego_s_ref"] = s_ref

        if self.mode == "joint":
            A = np.full((K, 3), 1 / 3) if alpha_in is None else alpha_in
            if not np.isfinite(A).all() or (A < 0).any():
                raise ValueError(f"alpha = {alpha}: need three finite weights >= 0 per NV")
            # The estimator returns weights like 1e-13 where the true weight is 0.  Such a
            # coefficient beside O(1..1e3) ones made Gurobi's presolve report wrong "optimal"
            # plans (an audit: 12 instances, all with such weights, costs up to 23x the
            # optimum; bnb was right on all).  Zeroing changes the cost by ~1e-13 (s - s_ref)^2.
            tot = np.maximum(A.sum(axis=1, keepdims=True), 1e-300)
            A = np.where(A < ALPHA_SNAP * tot, 0.0, A)
            s_ref_n = R0[:, None] + self.nv_v_refs[:, None] * tk[None, :]
            w_n, Q, Q_diag = self._nv_w, self._nv_Q, self._nv_Q_mem[::4 * N + 1]
            for i in range(K):
                ref_n = self._nv_ref[i]
                ref_n[:N] = s_ref_n[i]
                w_n[:N], w_n[N:2 * N], w_n[2 * N:3 * N] = A[i, 0], A[i, 1], A[i, 2]
                Q_diag[:] = 2 * w_n   # 2 diag(w_n)
                ev["nv_costs"][i].UpdateCoefficients(
                    Q, -2 * w_n * ref_n, float(np.sum(w_n * ref_n**2)), is_convex=True)
            last.update(alpha=A, nv_s_ref=s_ref_n)
        # Every array in `last` is this update's own (copied from the inputs or computed here,
        # never a buffer reused later), so the record can freeze them without copies.
        return MiqpUpdate(**last)

    def _update_entry(self, x_ego, X, ent, ul_applied, pred, v_hi_n, s_hi_n, a_hi,
                      can_ahead, seq_ok, ego_lo) -> dict:
        """Coefficients and bounds of the entry rows (E) for one solve; what the update
        records of them.  Row p J + j of NV q: E_j x_e(p) - F_j x_n(p) - M beta_q(p+1)
        - M c_p ul >= margin + f_j - e_j - 2 M + M c0_p, with ent_p = c_p ul + c0_p the lane
        sequence's entry indicator of period p (:func:`entry_rows.sequence_link`).  A row is
        on only for an NV with another target-lane NV ahead of it (in front of a lone NV the
        ego may enter and speed away: the paper's merges, docs/safety.md section 6), at
        p < ``ego_mpc.entry_periods`` where some admissible sequence enters in
        period p, the ego can be ahead of the
        NV at step p+1 (``can_ahead`` (K1, N)), the grid time is before the NV's stop and the
        reachable sets do not already satisfy it.  ``ent`` (N+1, N): the lane sequences'
        entry periods (:func:`entry_rows.entry_periods`).  ``ego_lo``: the ego's lowest reachable
        positions and speeds at steps 1..N (``_reachable_bounds``, computed by ``update``)."""
        N, veh, en = self.N, self.vehicle, self.entry
        J = en.n_grid
        E, e0 = en.ego(en.ego_stop_grid(float(x_ego[1]), float(x_ego[2])))
        need = np.zeros((self.K1, N, J), bool)
        # ent (_lateral_rows), E and e0 (EntryRows) are cached arrays: the record gets copies.
        out = {"entry": ent.copy(), "entry_E": E.copy(), "entry_e0": e0.copy(),
               "entry_need": need}
        if self.p.entry_periods == 0:   # no row is ever on: they keep their built (empty) form
            return out
        c, c0 = sequence_link(ent, ul_applied)
        F, f0 = en.F, en.f0
        rhs0 = en.margin + f0 - e0  # (J,)
        s_lo, v_lo = ego_lo
        s_lo_e = np.concatenate([[x_ego[0]], s_lo[:-1]])  # the ego at t_p, p = 0..N-1
        v_lo_e = np.concatenate([[x_ego[1]], v_lo[:-1]])
        ae_lo = min(float(x_ego[2]), veh.u_min_m_s2)
        any_ent = (ent if seq_ok is None else ent[np.asarray(seq_ok, bool)]).any(axis=0)
        # Rows for NV i only where a target-lane NV is ahead of it now: the ego entering in
        # front of NV i would sit between a leader that caps its speed-away and NV i (the
        # pairing of policy/traffic.py); in front of a lone NV it can speed away (section 1 (d)).
        s_in = X[list(self.in_lane), 0]
        led = [bool(np.any(s_in > s_in[q])) for q in range(self.K1)]
        for q, i in enumerate(self.in_lane):
            # The NV at t_p: observed (p = 0), else its reachable (joint) or fixed upper state.
            if pred is None:
                xs_hi = np.concatenate([[X[i, 0]], s_hi_n[i, :-1]])
                xv_hi = np.concatenate([[X[i, 1]], v_hi_n[i, :-1]])
                xa_hi = np.full(N, max(float(X[i, 2]), a_hi))
                xa_hi[0] = X[i, 2]
            else:
                full = np.vstack([X[i][None, :], pred[i][:-1]])
                xs_hi, xv_hi, xa_hi = full[:, 0].copy(), full[:, 1].copy(), full[:, 2].copy()
            A = lb = None   # allocated at the first row needed
            for p_ in range(N):
                if not (led[q] and p_ < self.p.entry_periods and any_ent[p_]
                        and can_ahead[q, p_]):
                    continue
                n_need = min(J, en.grid_size(float(xv_hi[p_]), float(xa_hi[p_])))
                lhs_min = (E[:, 0] * s_lo_e[p_] + E[:, 1] * max(v_lo_e[p_], 0.0)
                           + E[:, 2] * ae_lo
                           - (F[:, 0] * xs_hi[p_] + F[:, 1] * xv_hi[p_] + F[:, 2] * xa_hi[p_]))
                need[q, p_, :n_need] = lhs_min[:n_need] < rhs0[:n_need]
                M = np.maximum(rhs0 - lhs_min, 0.0) + M_MARGIN_M
                for j in np.flatnonzero(need[q, p_]):
                    if A is None:
                        A, lb = np.zeros((N * J, 8 * N)), np.full(N * J, -np.inf)
                    r = p_ * J + j
                    A[r, [p_, N + p_, 2 * N + p_]] = E[j]
                    A[r, [3 * N + p_, 4 * N + p_, 5 * N + p_]] = -F[j]
                    A[r, 6 * N + p_] = -M[j]
                    A[r, 7 * N:] = -M[j] * c[p_]
                    lb[r] = rhs0[j] - 2 * M[j] + M[j] * c0[p_]
            on = A is not None
            if not (on or self._entry_on[q]):
                continue   # no row needed, and the binding already has none
            if not on:
                A, lb = np.zeros((N * J, 8 * N)), np.full(N * J, -np.inf)
            self.entry_rows[q].evaluator().UpdateCoefficients(A, lb, np.full(N * J, np.inf))
            self._entry_on[q] = on
        return out

    def nv_witness(self, X: np.ndarray) -> np.ndarray:
        """Positions s_i(k), k = 1..N, of one admissible joint NV trajectory: every follower
        brakes (command u_min) and every chain head coasts (command 0), each command clipped
        into its admissible range and into what keeps 0 <= v <= v_max at the next sample.
        Shape (K, N) [m].  The NV-NV spacing rows never ask more than this trajectory keeps."""
        N, veh = self.N, self.vehicle
        Ad = self.models.Ad_nv
        b0, b1, b2 = (float(c) for c in self.models.Bd_nv[:, 0])
        u_min, v_max = veh.u_min_m_s2, veh.v_max_m_s
        out = np.empty((self.K, N))
        for i in range(self.K):
            x = np.array(X[i], float)
            v = float(x[1])
            target = u_min if self.nv_leaders[i] >= 0 else 0.0
            row = []
            for k in range(N):
                # The free response by the same matrix-vector product; the rest in scalars
                # (each the same IEEE operation as its array form).
                f0, f1, f2 = (Ad @ x).tolist()
                lo = max(u_min, -f1 / b1)
                hi = min(veh.u_max(v), (v_max - f1) / b1)
                u = min(max(target, lo), hi) if lo <= hi else hi
                s, v = f0 + b0 * u, f1 + b1 * u
                x[0], x[1], x[2] = s, v, f2 + b2 * u
                row.append(s)
            out[i] = row
        return out

    def extrapolate(self, x_nv: np.ndarray, mode: str) -> np.ndarray:
        """Constant-velocity or constant-acceleration NV prediction at k = 1..N, shape (N, 3).

        Speeds are clamped to [0, v_max]: a decelerating NV stops rather than reverses."""
        N, dt = self.N, self.dt
        s0, v0, a0 = map(float, x_nv)
        a = 0.0 if mode == "cv" else a0
        rows = []
        s, v = s0, v0
        vmax = self.vehicle.v_max_m_s
        for k in range(N):
            v_next = min(max(v + a * dt, 0.0), vmax)
            s += 0.5 * (v + v_next) * dt  # exact for constant a until the clamp
            v = v_next
            rows.append((s, v, a if 0.0 < v < vmax else 0.0))
        return np.array(rows, float)

    # ------------------------------------------------------------------ results
    def unpack(self, x: np.ndarray, t0: float) -> Plan:
        """A decision vector as a :class:`Plan`."""
        N, K, sl = self.N, self.K, self._slices
        x = np.asarray(x, float)
        ul = np.round(x[sl["ul"]])
        ua = x[sl["ua"]]
        un = x[sl["un"]].reshape(K, N) if "un" in sl else np.zeros((K, N))
        beta = np.zeros((K, N))
        beta[list(self.in_lane)] = np.round(x[sl["beta"]]).reshape(self.K1, N)
        xn = self.nv_states_of(x)
        return Plan(
            t0=t0,
            ego_states=x[sl["xe"]].reshape(5, N + 1).T.copy(),
            ego_inputs=np.column_stack([ua, ul]),
            nv_states=xn,
            nv_inputs=un,
            beta=beta,
            mu=np.round(x[sl["mu"]]),
            rho=np.round(x[sl["rho"]]),
            x=x.copy(),
        )

    def shifted_guess(self, plan: Plan) -> np.ndarray:
        """The previous plan shifted one step (last step repeated): a first incumbent."""
        idx = self._shift_index
        if idx is None:   # the shift as a gather: where each entry of the guess comes from
            sl = self._slices
            idx = np.arange(self.num_vars)
            src = idx.copy()

            def shift(name: str, width: int) -> None:
                # Matrix variables are stored column-major (Drake's order).
                block = src[sl[name]].reshape(width, -1).T
                idx[sl[name]] = np.vstack([block[1:], block[-1:]]).T.reshape(-1)

            shift("xe", 5)
            for i in range(self.K):
                shift(f"xn{i}", 3)
                if "un" in sl:
                    shift(f"un{i}", 1)
            for j in range(self.K1):
                shift(f"beta{j}", 1)
            for name in ("ua", "ul", "mu", "rho"):
                shift(name, 1)
            self._shift_index = idx
        return plan.x[idx]

    def first_command(self, x: np.ndarray) -> tuple[float, float]:
        """The ego's first command (u_a, u_l) of a decision vector (u_l rounded, as in
        :meth:`unpack`)."""
        sl = self._slices
        return float(x[sl["ua"]][0]), float(np.round(x[sl["ul"]][0]))

    def branch_priority(self) -> np.ndarray:
        """Branch on lane commands first (early steps first), then ahead/behind, then the rest:
        the lane commands fix l over the horizon and with it most other binaries."""
        N, sl = self.N, self._slices
        pr = np.zeros(self.num_vars, dtype=int)
        pr[sl["ul"]] = 3 * N + np.arange(N, 0, -1)
        pr[sl["beta"]] = 2 * N + np.tile(np.arange(N, 0, -1), self.K1)
        pr[sl["mu"]] = N + np.arange(N, 0, -1)
        pr[sl["rho"]] = np.arange(N, 0, -1)
        return pr
