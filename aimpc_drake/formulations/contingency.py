"""The contingency MIQP: one program with a branch per hypothesis on the NV nearest the ego.

The joint MIQP (:mod:`aimpc_drake.formulations.joint_miqp`) predicts the NV as a rational agent
with the imputed weights: where that agent yields, the ego plans on it yielding.  This program
plans against H = 3 futures of one NV at once and hedges its first inputs:

==============  =====================================================================
hypothesis      the target NV's future in its branch
==============  =====================================================================
``rational``    today's joint prediction: its commands are variables, its cost
                J_NV(alpha) with the imputed weights is in the branch's objective
``indifferent`` its own reference-speed tracking, ignoring the ego: the held command
                u = (v_ref - v) / ``indifferent_tau_s`` per period, clipped into the
                admissible range (a fixed trajectory)
``contesting``  the ``aggressive`` driver's rule while it contests a cut-in, rolled out
                over the horizon: u = u_max(v) until v_ref + ``contest_dv_m_s``, then the
                command that holds that speed (a fixed trajectory, closing the gap)
==============  =====================================================================

Each branch h is one :class:`~aimpc_drake.formulations.joint_miqp.JointMiqp` in joint mode
(K-form, every NV a block): its own ego states and commands, its own ahead/behind, lane (mu,
rho) binaries and lane command, and every row of that program (dynamics, admissibility,
eq. (3) collision rows, lane linkage and band between samples, ramp end and its way out, no
reversing, the lane discipline, NV-NV spacing).  The composite ``prog`` holds the branches'
own constraint bindings (one object: updating a branch updates the composite) and adds:

* **fixed hypotheses** (indifferent, contesting): the target NV's commands bounded to the
  hypothesis's commands (its states then follow by the branch's own dynamics rows: the
  fixed trajectory of JointMiqp's CV/CA modes, by bounds); its weights set to 0 in that branch
  (its cost is then the constant NV_U_REG u^2: a prediction, not an agent); its NV-NV spacing
  rows (as leader or follower) are dropped in that branch (the hypothesis is its own);
* **non-anticipativity**: the first ``shared_steps`` ego inputs (u_a(k), u_l(k),
  k < shared_steps) are equal in every branch (rows ``x_h - x_0 = 0``).  Three steps by
  default (``ContingencyParams.shared_steps``): the inputs applied before the NV's answer to a
  lane change started now can be measured (docs/contingency.md), so no branch may plan on
  knowing its hypothesis earlier, and each branch must stay feasible with them;
* **cost**: sum_h p(h) J_h, J_h the branch's joint cost (ego, NVs, lane-command change), with
  the belief p given at each update (p(h) > 0: every branch is weighted).

**The cut-in made.**  The hypotheses are three answers of the NV to a cut-in.  Once the ego's
body is in the target lane (l > l_in, where the program's collision rows apply), the NV has
either let the ego in or not, and (as the ``aggressive`` driver, which then follows the ego by
IDM) it is predicted by the joint model in every branch: no hypothesis drives into a car
already in its lane, which would make every plan infeasible.

**Branch cap** (K NVs): only the target-lane NV nearest the ego along the road (the one whose
gap the ego's slot decision is about, :func:`target_nv`) gets the three hypotheses; every other
NV has the joint (rational) prediction in every branch.  So there are always H = 3 branches,
whatever K; without a target-lane NV the three branches are the same joint program.

Solvers: the composite is a plain ``MathematicalProgram`` (the gurobipy backend solves it
through the seam); the exact structured search over the branches is
:mod:`aimpc_drake.solvers.contingency_bnb`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from ..models import DiscreteModels
from ..params import ContingencyParams, EgoMpcParams, RoadParams, VehicleParams
from .joint_miqp import JointMiqp, Plan

HYPOTHESES = ("rational", "indifferent", "contesting")
H = len(HYPOTHESES)
FIXED = (False, True, True)  # which hypotheses fix the target NV's trajectory
ROLLOUT_MARGIN = 1e-9  # [m/s^2] fixed commands kept this far inside their admissible range


def target_nv(x_ego: np.ndarray, x_nv: np.ndarray, in_lane) -> int:
    """The target-lane NV nearest the ego along the road (index into the K NVs), -1 if none."""
    if not len(in_lane):
        return -1
    xs = np.asarray(x_nv, float)[list(in_lane), 0]
    return int(in_lane[int(np.argmin(np.abs(xs - float(x_ego[0]))))])


def hypothesis_rollout(kind: str, x0: np.ndarray, v_ref: float, vehicle: VehicleParams,
                       models: DiscreteModels, N: int, params: ContingencyParams
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(commands (N,), states (N+1, 3)) of a fixed hypothesis (``indifferent`` or
    ``contesting``) for an NV at ``x0`` = [s, v, a] under the exact discrete NV model.

    Each period's held command is the hypothesis's law clipped into what the joint program
    admits for an NV: u >= u_min, u <= m_i v + b_i, and 0 <= v <= v_max at the next sample
    (kept ``ROLLOUT_MARGIN`` inside), so a branch that fixes these commands is feasible in its NV
    rows."""
    Ad, b = models.Ad_nv, models.Bd_nv[:, 0]
    x = np.array(x0, float)
    us, xs = np.empty(N), np.empty((N + 1, 3))
    xs[0] = x
    v_top = v_ref + params.contest_dv_m_s
    for k in range(N):
        free = Ad @ x
        v = float(x[1])
        if kind == "indifferent":
            u = (v_ref - v) / params.indifferent_tau_s
        elif kind == "contesting":
            u = min(vehicle.u_max(max(v, 0.0)), (v_top - free[1]) / b[1])
        else:
            raise ValueError(f"hypothesis {kind!r}: fixed ones are indifferent, contesting")
        lo = max(vehicle.u_min_m_s2, -free[1] / b[1]) + ROLLOUT_MARGIN
        hi = min(vehicle.u_max(v), (vehicle.v_max_m_s - free[1]) / b[1]) - ROLLOUT_MARGIN
        u = hi if lo > hi else min(max(u, lo), hi)
        x = free + b * u
        us[k], xs[k + 1] = u, x
    return us, xs


@dataclass(frozen=True)
class ContingencyUpdate:
    """What one :meth:`ContingencyMiqp.update` set: each branch's
    :class:`~aimpc_drake.formulations.joint_miqp.MiqpUpdate` (the fixed branches' with the
    target NV's spacing rows dropped), the belief p (H,), the target NV (-1: none), the fixed
    hypotheses' commands ``nv_u`` (H, N) and states ``nv_traj`` (H, N+1, 3) of the target NV
    (NaN in the rational branch), and ``shared_steps``."""

    branches: tuple
    belief: np.ndarray
    target: int
    nv_u: np.ndarray
    nv_traj: np.ndarray
    shared_steps: int

    def __post_init__(self):
        for a in (self.belief, self.nv_u, self.nv_traj):
            a.flags.writeable = False

    def __deepcopy__(self, memo):
        return self

    @property
    def K(self) -> int:
        return self.branches[0].K

    def inputs(self) -> dict:
        """The keyword arguments of the update that made this record."""
        out = self.branches[0].inputs()
        # The rational branch carries the imputed weights unchanged.
        out["belief"] = np.array(self.belief)
        return out


@dataclass(frozen=True)
class ContingencyPlan:
    """A solved contingency MIQP: one :class:`Plan` per branch (each with its own part of the
    decision vector), the belief it was solved under, the target NV and the full vector."""

    plans: tuple
    belief: np.ndarray
    target: int
    x: np.ndarray


class ContingencyMiqp:
    """The contingency MIQP of one ego controller, built once (see the module docstring).

    Parameters as :class:`~aimpc_drake.formulations.joint_miqp.JointMiqp` (joint mode), and
    ``params`` (:class:`~aimpc_drake.params.ContingencyParams`).
    """

    @classmethod
    def from_scenario(cls, scenario, params: ContingencyParams | None = None, **kwargs):
        """The program of a scenario; ``params`` default to its ``contingency`` section."""
        params = scenario.contingency if params is None else params
        kwargs.setdefault("nv_lanes", tuple(n.lane for n in scenario.nvs))
        kwargs.setdefault("nv_leaders", scenario.nv_leaders())
        kwargs.setdefault("nv_follow_gap_m", scenario.nv_mpc.follow_gap_m)
        ego_mpc = kwargs.pop("ego_mpc", scenario.ego_mpc)
        return cls(scenario.vehicle, scenario.road, ego_mpc,
                   tuple(n.v_ref for n in scenario.nvs), params=params, **kwargs)

    def __init__(self, vehicle: VehicleParams, road: RoadParams, ego_mpc: EgoMpcParams,
                 nv_v_ref, *, params: ContingencyParams | None = None, nv_lanes=None,
                 nv_leaders=None, nv_follow_gap_m: float | None = None):
        self.params = cp = params if params is not None else ContingencyParams()
        if cp.shared_steps > ego_mpc.N:
            raise ValueError(f"contingency.shared_steps = {cp.shared_steps}: at most the "
                             f"horizon N = {ego_mpc.N}")
        self.branches = [JointMiqp(vehicle, road, ego_mpc, nv_v_ref, "joint",
                                   nv_lanes=nv_lanes, nv_leaders=nv_leaders,
                                   nv_follow_gap_m=nv_follow_gap_m) for _ in HYPOTHESES]
        base = self.base = self.branches[0]
        self.vehicle, self.road, self.p, self.mode = vehicle, road, ego_mpc, "joint"
        self.N, self.K, self.K1, self.dt = base.N, base.K, base.K1, base.dt
        self.models, self.in_lane = base.models, base.in_lane
        self.nv_lanes, self.nv_leaders, self.nv_v_refs = base.nv_lanes, base.nv_leaders, \
            base.nv_v_refs
        self.shared_steps = S = cp.shared_steps
        self.lead = 0   # the branch whose plan `unpack` shows: the likeliest at the last update
        N, K = self.N, self.K
        prog = self.prog = MathematicalProgram()
        self.offsets = []
        self._costs = []   # per branch: [(branch binding, composite binding, quadratic?)]
        for b in self.branches:
            self.offsets.append(prog.num_vars())
            prog.AddDecisionVariables(b.prog.decision_variables())
            for c in b.prog.GetAllConstraints():
                prog.AddConstraint(c)
            pairs = []
            for c in b.prog.GetAllCosts():
                ev = c.evaluator()
                if hasattr(ev, "Q"):
                    new = prog.AddQuadraticCost(ev.Q(), ev.b(), ev.c(), c.variables(),
                                                is_convex=True)
                    pairs.append((c, new, True))
                else:
                    new = prog.AddLinearCost(ev.a(), ev.b(), c.variables())
                    pairs.append((c, new, False))
            self._costs.append(pairs)
        self.n_branch_vars = base.num_vars
        self.num_vars = prog.num_vars()
        assert self.num_vars == H * self.n_branch_vars
        # Fixed hypotheses: the target NV's commands by bounds (free: infinite bounds).
        self.fix = [[prog.AddBoundingBoxConstraint(np.full(N, -np.inf), np.full(N, np.inf),
                                                   b.uns[i]) for i in range(K)]
                    for b in self.branches]
        # Non-anticipativity: the first S ego inputs of every branch equal branch 0's.
        eq = np.array([[1.0, -1.0]])
        for b in self.branches[1:]:
            for k in range(S):
                prog.AddLinearEqualityConstraint(eq, np.zeros(1), [b.ua[k], base.ua[k]])
                prog.AddLinearEqualityConstraint(eq, np.zeros(1), [b.ul[k], base.ul[k]])

    # ------------------------------------------------------------------ per-step update
    def update(self, t0: float, x_ego: np.ndarray, x_nv: np.ndarray, ul_applied: int,
               alpha: np.ndarray | None = None, ego_s_ref0: float = 0.0, nv_s_ref0=0.0,
               spacing_m: np.ndarray | None = None, belief=None) -> ContingencyUpdate:
        """Set every branch (``JointMiqp.update`` arguments) and the belief p (H,) (None: the
        prior); returns what was set (:class:`ContingencyUpdate`)."""
        N, K, base = self.N, self.K, self.base
        p = np.asarray(self.params.prior if belief is None else belief, float)
        if p.shape != (H,) or not np.all(np.isfinite(p)) or np.any(p <= 0) \
                or abs(p.sum() - 1) > 1e-6:
            raise ValueError(f"belief = {belief!r}: need {H} probabilities > 0 summing to 1")
        X = np.asarray(x_nv, float)
        if X.shape != (K, 3):
            raise ValueError(f"x_nv shape {X.shape}: need {(K, 3)} (s, v, a per NV)")
        A = np.full((K, 3), 1 / 3) if alpha is None else np.array(alpha, float).reshape(K, 3)
        tgt = target_nv(np.asarray(x_ego, float), X, self.in_lane) if np.all(
            np.isfinite(X)) else -1
        if float(np.asarray(x_ego, float)[3]) > base.l_in:
            tgt = -1   # the cut-in is made: every branch is the joint prediction
        nv_u, nv_traj = np.full((H, N), np.nan), np.full((H, N + 1, 3), np.nan)
        self.lead = int(np.argmax(p))
        ups = []
        for h, (kind, fixed, b) in enumerate(zip(HYPOTHESES, FIXED, self.branches)):
            fixed = fixed and tgt >= 0
            a_h = A.copy()
            if fixed:
                a_h[tgt] = 0.0
            up = b.update(t0, x_ego, X, ul_applied, alpha=a_h, ego_s_ref0=ego_s_ref0,
                          nv_s_ref0=nv_s_ref0, spacing_m=spacing_m)
            for i in range(K):
                self.fix[h][i].evaluator().set_bounds(np.full(N, -np.inf), np.full(N, np.inf))
            if fixed:
                u, xs = hypothesis_rollout(kind, X[tgt], float(self.nv_v_refs[tgt]),
                                           self.vehicle, self.models, N, self.params)
                nv_u[h], nv_traj[h] = u, xs
                self.fix[h][tgt].evaluator().set_bounds(u, u)
                drop = [q for q, pair in enumerate(b.nv_pairs) if tgt in pair]
                if drop:
                    nn = np.array(up.nv_spacing, float)
                    for q in drop:
                        nn[q] = -np.inf
                        b.nv_spacings[q].evaluator().set_bounds(np.full(N, -np.inf),
                                                                np.full(N, np.inf))
                    up = dataclasses.replace(up, nv_spacing=nn)
            ups.append(up)
            for src, dst, quad in self._costs[h]:
                ev = src.evaluator()
                if quad:
                    dst.evaluator().UpdateCoefficients(p[h] * ev.Q(), p[h] * ev.b(),
                                                       p[h] * ev.c(), is_convex=True)
                else:
                    dst.evaluator().UpdateCoefficients(p[h] * ev.a(), p[h] * ev.b())
        return ContingencyUpdate(tuple(ups), p.copy(), tgt, nv_u, nv_traj, self.shared_steps)

    # ------------------------------------------------------------------ results
    def branch_x(self, x: np.ndarray, h: int) -> np.ndarray:
        """Branch h's part of a composite decision vector (a JointMiqp vector)."""
        o = self.offsets[h]
        return np.asarray(x, float)[o:o + self.n_branch_vars]

    def compose(self, xs) -> np.ndarray:
        """The composite vector of H branch vectors."""
        return np.concatenate([np.asarray(x, float) for x in xs])

    def unpack_all(self, x: np.ndarray, t0: float, belief=None, target: int = -1
                   ) -> ContingencyPlan:
        """A composite decision vector as a :class:`ContingencyPlan`."""
        x = np.asarray(x, float)
        plans = tuple(b.unpack(self.branch_x(x, h), t0) for h, b in enumerate(self.branches))
        p = np.asarray(self.params.prior if belief is None else belief, float)
        return ContingencyPlan(plans, p.copy(), int(target), x.copy())

    def unpack(self, x: np.ndarray, t0: float, lead: int | None = None) -> Plan:
        """Branch ``lead``'s :class:`Plan` (default: the likeliest branch of the last update)
        with the composite vector as its ``x`` (the warm start of :meth:`shifted_guess`); the
        first ego input is every branch's."""
        lead = self.lead if lead is None else lead
        plan = self.branches[lead].unpack(self.branch_x(x, lead), t0)
        return dataclasses.replace(plan, x=np.asarray(x, float).copy())

    def first_command(self, x: np.ndarray) -> tuple[float, float]:
        """The ego's first command (u_a, u_l), as :meth:`unpack` gives it (branch ``lead``'s,
        which every branch shares)."""
        return self.branches[self.lead].first_command(self.branch_x(x, self.lead))

    def shifted_guess(self, plan: Plan) -> np.ndarray:
        """The previous composite plan shifted one step, branch by branch."""
        return self.compose([b.shifted_guess(b.unpack(self.branch_x(plan.x, h), plan.t0))
                             for h, b in enumerate(self.branches)])

    def branch_priority(self) -> np.ndarray:
        return np.concatenate([b.branch_priority() for b in self.branches])
