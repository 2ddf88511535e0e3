"""Structured branch-and-bound for the joint MIQP (the ``bnb`` backend's path for `JointMiqp`).

The generic OSQP branch-and-bound (:mod:`aimpc_drake.solvers.bnb`) branches on one binary at a
time and solves node QPs on the full state-space form, whose long dynamics-equality chains OSQP
converges on poorly.  This module exploits what the merge MIQP is made of; it stays EXACT:

1. **Branch on the lane command first.**  Under the single-switch lane discipline the lane
   command has only N + 1 feasible sequences (switch at step j = 0..N-1, or never).  The lateral
   dynamics do not depend on u_a, so each sequence fixes l(k) over the horizon.
2. **Propagate.**  With l fixed, the other binaries are decided by dominance, not by search:
   mu_k = 1 exactly where l > l_in anywhere on the two periods next to step k (sampled at 8
   sub-steps each, ``MiqpUpdate.mu_req``; mu = 1 only adds constraints, so mu = 0
   is optimal wherever it is allowed); rho_k = 1 exactly where l(j) >= l_clear for all j >= k
   (rho = 1 only relaxes the ramp-end and way-out bounds; the suffix form satisfies the monotone
   cut); beta_k = 0 where mu_k = 0.  The way-out rows (gated by rho like the ramp rows) and the
   no-reversing rows (always on) are rows of every node QP.
3. **Branch on the side** (ahead / behind) of *side groups*, per NV of the ego's target lane
   (K NVs: ``JointMiqp.in_lane``; left-lane NVs have no sides, and lane sequences whose lateral
   response would put the ego's body into the left lane are dropped, ``lane_seq_ok``): runs of
   consecutive in-lane steps whose side cannot differ.  With several target-lane NVs the sides
   at one step form a **slot** (which gap of the lane the ego is in): for a leader a and its
   follower b whose spacing (the NV-NV row of the joint prediction, or the fixed CV/CA
   prediction) keeps s_a - s_b > -(d_a + d_b), the ego cannot be ahead of a and behind b, so
   "ahead of a" implies "ahead of b" and "behind b" implies "behind a"; where the slot between
   them is empty (their largest separation, from the fixed prediction or the reachable ds
   ranges, is shorter than d_a + d_b), "behind a" implies "behind b" and "ahead of b" implies
   "ahead of a".  These implications
   are propagated to a fixpoint after every branching (a conflict drops the node), so a
   branching on one NV's side splits the remaining slots in two and fixes the others.  Two in-lane steps k, k+1 are linked when a flip between them
   would need |Δs| to change by d_k + d_k+1 (their spacings) in one period, more than the
   largest relative speed from the reachable sets allows (``side_link`` of the update, any
   per-step spacing); with the default spacing every pair is linked (2 (L + gap) > v_max dt)
   and a group is a whole block of in-lane steps.  Where a pair is not linked the side is
   branched on per step, so the search is exact for every spacing JointMiqp accepts.  Sides
   excluded by the reachable ds range are fixed before any QP (``ds_range``).
4. **Bound.**  A node is (lane sequence, sides fixed so far); its QP has the collision rows of
   its fixed sides only (a relaxation of the disjunction at the free steps).  Best-bound
   search: the root bound of every sequence is the collision-free QP of the smallest first
   rho = 1 step r (a larger r only adds ramp rows), each node's own QP is solved when it is
   popped and the node re-queued under its bound (lazy evaluation); QPs are memoised on
   (r, fixed sides), which sequences share.  Once the collision-free QP of some r is
   infeasible, every node with a larger r is too.  Nodes are pruned when their bound is
   within the relative gap ``REL_GAP`` of the incumbent.  Bounds come from the QP engine's
   dual vector through the rigorous dual-bound formula (`OsqpQP.dual_bound`); the commands have
   the implied bounds u_min <= u <= max over the speed range of min(m_i v + b_i), so the dual
   residual is cancelled exactly and the bounds need no radius assumption.
5. **Leaves.**  A node whose QP solution keeps every group on one side (within FEAS_TOL / 2)
   is solved: that point is optimal for the node.  Otherwise the group violated most on its
   better side is branched on (two children: ahead, behind).  The proven bound reported is the
   minimum over the open nodes, the unresolved nodes and the dual bounds of the leaves, so
   ``status == "optimal"`` means a proven relative gap.
6. **Condense.**  Every node QP has only the (1 + K) N (joint) or N (CV/CA) acceleration
   commands as variables: the states are eliminated through the exact discrete dynamics, once.  The Hessian
   and constraint matrix are the same for all nodes; nodes differ only in row bounds.
7. **QP engine.**  Node QPs are small and dense, so they are solved by DAQP, a dense dual
   active-set method with exact optima, when it is installed (the default dependency), else by
   OSQP (``qp_engine``; both tested to agree).  Bounds from either come from the same rigorous
   dual-bound formula applied to the solver's multipliers.  A DAQP "infeasible" is accepted
   only with a verified Farkas certificate (from DAQP, cheapest first) or when HiGHS's simplex
   agrees, see :mod:`aimpc_drake.solvers.daqp_qp`; nodes dominated by a proven-infeasible one
   (smaller r, a subset of its fixed sides) are not solved.
8. **Rows.**  The search models the rows JointMiqp has today (dynamics, admissibility, speed
   bounds, collision per side, ramp end, lane discipline and linkage through the propagation).
   A row family it does not model is still enforced by the final check against the program:
   a point that violates it is rejected and its node counts as unresolved in the bound (the
   search's QPs are then relaxations, so its bounds stay valid): a final gap above REL_GAP is
   flagged in ``detail``, above ``MAX_UNRESOLVED_GAP`` = 1e-3 the status is ``error`` without a
   point, as in the generic tree; never a wrong "optimal".

The returned point is assembled into the full decision vector of ``JointMiqp.prog`` and checked
against that program's own constraints (violation <= ``FEAS_TOL``; through the extracted matrix
form when the caller has it, else through Drake's ``CheckSatisfied`` so that the structured path
needs no extraction at all); the cost is the program's.
"""

from __future__ import annotations

import heapq
import itertools
import time

import dataclasses

import numpy as np
import scipy.sparse as sp

from .bnb import FEAS_TOL, MAX_UNRESOLVED_GAP, OSQP_SETTINGS, REL_GAP, OsqpQP
from .daqp_qp import HAVE_DAQP, DaqpQP
from .extract import MiqpData, program_checker

# The QP engine under the tree: DAQP (dense dual active set: exact node optima, ~3x faster here,
# see docs/performance.md) when installed, else OSQP.  Per solver: ``StructuredMergeBnb.qp_engine``.
QP_ENGINES = {"osqp": OsqpQP, "daqp": DaqpQP}
DEFAULT_QP_ENGINE = "daqp" if HAVE_DAQP else "osqp"
# Lateral roll-outs whose ramp binaries a solver keeps (as JointMiqp's LATERAL_CACHE: the lane
# change's states recur).
RHO_MEMO_MAX = 32


def _prediction(Ad: np.ndarray, b: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Phi (N, n, n) and Gamma (N, n, N): x(k+1) = Phi[k] x0 + Gamma[k] u."""
    n = Ad.shape[0]
    Phi = np.empty((N, n, n))
    Gam = np.zeros((N, n, N))
    P = np.eye(n)
    for k in range(N):
        P = Ad @ P
        Phi[k] = P
        # x(k+1) = A x(k) + b u(k)
        if k > 0:
            Gam[k] = Ad @ Gam[k - 1]
        Gam[k][:, k] = b
    return Phi, Gam


class StructuredMergeBnb:
    """Exact structured B&B for one `JointMiqp` (see the module docstring)."""

    def __init__(self, miqp, qp_engine: str = DEFAULT_QP_ENGINE):
        if qp_engine not in QP_ENGINES or (qp_engine == "daqp" and not HAVE_DAQP):
            raise ValueError(f"qp_engine {qp_engine!r}: available "
                             f"{[k for k in QP_ENGINES if k != 'daqp' or HAVE_DAQP]}")
        self.qp_engine = qp_engine
        self.m = m = miqp
        N, veh, K = m.N, m.vehicle, m.K
        self.N, self.K, self.K1 = N, K, m.K1
        self.in_lane = m.in_lane
        self.joint = m.mode == "joint"
        Ad, Bd = m.models.Ad, m.models.Bd
        assert np.allclose(Ad[:3, 3:], 0) and np.allclose(Bd[:3, 1], 0)
        self.Phi, self.Gam = _prediction(Ad[:3, :3], Bd[:3, 0], N)
        self._He, self._Hn = None, {}   # Hessian blocks of _qp_data (ego; NV per weights)
        self.Phi_n, self.Gam_n = _prediction(m.models.Ad_nv, m.models.Bd_nv[:, 0], N)
        # Variables z: the ego's commands u_a (N), then (joint) each NV's commands (N each).
        nz = N * (1 + K) if self.joint else N
        self.nz = nz
        S, V = self.Gam[:, 0, :], self.Gam[:, 1, :]
        Sn, Vn = self.Gam_n[:, 0, :], self.Gam_n[:, 1, :]

        def place(M, car):
            """M (rows, N) in the columns of car -1 (the ego) or NV i."""
            out = np.zeros((M.shape[0], nz))
            c0 = 0 if car < 0 else N * (1 + car)
            out[:, c0:c0 + N] = M
            return out

        # Rows: ego admissibility (2N), ego speed (N), [per NV: admissibility (2N), speed (N)],
        # [NV-NV spacing (N per leader/follower pair)], collision (2N per target-lane NV:
        # ahead rows then behind rows), ramp (N), way out (N K_s), no reversing (N n_b).
        # u >= u_min (and the implied upper bound) are variable bounds.
        Vfull = np.vstack([np.zeros((1, N)), V[:-1]])  # v(k), k = 0..N-1
        Vnfull = np.vstack([np.zeros((1, N)), Vn[:-1]])
        self._Vfull = Vfull
        blocks = []
        I = np.eye(N)
        for mi in (veh.m1_1_s, veh.m2_1_s):
            blocks.append(place(I - mi * Vfull, -1))
        blocks.append(place(V, -1))
        if self.joint:
            for i in range(K):
                for mi in (veh.m1_1_s, veh.m2_1_s):
                    blocks.append(place(I - mi * Vnfull, i))
                blocks.append(place(Vn, i))
            for j, i in m.nv_pairs:  # s_leader - s_follower >= d_nn
                blocks.append(place(Sn, j) - place(Sn, i))
        nrow = sum(b.shape[0] for b in blocks)
        self.r_pairs = slice(nrow - N * len(m.nv_pairs) if self.joint else nrow, nrow)
        # Collision rows: one family per side and target-lane NV, row k of a family belongs to
        # step k + 1 (ahead: ds_k >= d_k, behind: -ds_k >= d_k, ds_k = ds0_k + Cc[k] z, ds the
        # ego's position minus the NV's).  Only the family of a step's fixed side is active.
        Cc = [place(S, -1) - (place(Sn, i) if self.joint else 0.0) for i in m.in_lane]
        # With a time gap T (JointMiqp.time_gap) the follower's speed joins its side's rows:
        # ahead ds_k - T v_n(k+1) >= d_k, behind -ds_k - T v_e(k+1) >= d_k (offsets in
        # solve_update); T = 0: exactly the rows above.
        self.time_gap = T = m.time_gap
        if T > 0:
            coll = [np.vstack([c - (T * place(Vn, i) if self.joint else 0.0),
                               -c - T * place(V, -1)]) for c, i in zip(Cc, m.in_lane)]
        else:
            coll = [np.vstack([c, -c]) for c in Cc]
        blocks += coll
        self.r_coll = slice(nrow, nrow + 2 * N * self.K1)  # per NV j: [ahead; behind]
        nrow += 2 * N * self.K1
        blocks.append(place(S, -1))
        self.r_ramp = slice(nrow, nrow + N)
        nrow += N
        # The safety rows (see JointMiqp._build): the ramp-end way out, rho-gated like the ramp
        # rows (bounds set per node from r), and no reversing inside a period (fixed bounds).
        Ac = self.Gam[:, 2, :]
        Cs, Ks = m.stop_C, m.n_stop
        self._stop_coef = Cs
        stop = np.vstack([S[k] + Cs[i, 0] * V[k] + Cs[i, 1] * Ac[k]
                          for k in range(N) for i in range(Ks)])
        blocks.append(place(stop, -1))
        self.r_stop = slice(nrow, nrow + N * Ks)
        nrow += N * Ks
        phi, Tb = m.norev_phi, m.norev_T
        nb = len(phi)
        nr = np.zeros((N * nb, N))
        for p_ in range(N):
            for b in range(nb):
                if p_ > 0:
                    nr[p_ * nb + b] = V[p_ - 1] + veh.tau_s * phi[b] * Ac[p_ - 1]
                nr[p_ * nb + b, p_] += Tb[b]
        blocks.append(place(nr, -1))
        self.r_norev = slice(nrow, nrow + N * nb)
        self.C = np.vstack(blocks)
        self.C_coll = self.C[self.r_coll]  # (2 N K1, nz)
        self._Csp = sp.csc_matrix(self.C)
        self._cache: dict = {}
        self._leaf_check = None  # the program's (feasible, objective), its bindings read once
        self._P_pattern = None   # the condensed Hessian's CSC index arrays
        self._H_last = None      # (NV weights' bytes, H, its CSC form) of the last update
        self._lu_template = None  # the row bounds' fixed (infinite) entries
        self._UL = {}   # _candidates: the lane-command sequences per lane command applied
        self._RHO = {}  # _candidates: (RHO, R) per lateral roll-out (its bytes)
        self._unset = np.full((self.K1, N), -1, dtype=int)   # _candidates: no group / side
        self._in_lane_idx = np.array(self.in_lane, dtype=int)   # rows of the target-lane NVs
        self._side_vals = np.array([1, 0])[None, :, None]   # bounds_for: ahead, behind rows

    # ------------------------------------------------------------------ per solve
    def _u_upper(self, v0: float) -> float:
        """Implied upper bound on an acceleration command [m/s^2]: u <= min_i (m_i v + b_i)
        for a speed v in [min(0, v0), max(v_max, v0)] (v0: the measured speed at k = 0)."""
        veh = self.m.vehicle
        v_lo, v_hi = min(0.0, v0), max(veh.v_max_m_s, v0)
        return min(max(mi * v_lo + bi, mi * v_hi + bi)
                   for mi, bi in ((veh.m1_1_s, veh.b1_m_s2), (veh.m2_1_s, veh.b2_m_s2)))

    def _qp_data(self, st) -> tuple[MiqpData, dict]:
        """Condensed Hessian, gradient and fixed row bounds for the current update."""
        m, N, veh, p, K = self.m, self.N, self.m.vehicle, self.m.p, self.K
        x_e, X = st.x_ego, st.x_nv
        fe = np.einsum("kij,j->ki", self.Phi, x_e[:3])  # free response (N, 3)
        S, V, A = self.Gam[:, 0, :], self.Gam[:, 1, :], self.Gam[:, 2, :]
        w = m._ego_w
        s_ref, v_ref = st.ego_s_ref, p.v_ref_m_s
        g = np.zeros(self.nz)
        c = 0.0
        if self._He is None:   # the ego's block: fixed by the program
            self._He = 2 * (S.T @ (p.q_s * w[:, None] * S) + V.T @ (p.q_v * w[:, None] * V)
                            + A.T @ (p.q_a * w[:, None] * A) + p.q_ua * np.eye(N))
        He = self._He
        es, ev, ea = fe[:, 0] - s_ref, fe[:, 1] - v_ref, fe[:, 2]
        ge = 2 * (S.T @ (p.q_s * w * es) + V.T @ (p.q_v * w * ev) + A.T @ (p.q_a * w * ea))
        c += float(np.sum(w * (p.q_s * es**2 + p.q_v * ev**2 + p.q_a * ea**2)))
        g[:N] = ge
        fn = np.einsum("kab,ib->ika", self.Phi_n, X)  # (K, N, 3) free responses of the NVs
        xu = np.full(self.nz, self._u_upper(float(x_e[1])))
        Sn, Vn, An = self.Gam_n[:, 0, :], self.Gam_n[:, 1, :], self.Gam_n[:, 2, :]
        # The Hessian is a function of the NV weights (the ego's block is fixed): the last
        # update's matrix (and its CSC form, the same object) is kept while they stay.
        h_key = (np.asarray(st.alpha, float).tobytes() if self.joint else b"")
        reuse = self._H_last is not None and self._H_last[0] == h_key
        if reuse:
            _, H, Hp = self._H_last
        else:
            H = np.zeros((self.nz, self.nz))
            H[:N, :N] = He
        if self.joint:
            for i in range(K):
                a = st.alpha[i]
                ns, nv, na = fn[i, :, 0] - st.nv_s_ref[i], fn[i, :, 1] - m.nv_v_refs[i], \
                    fn[i, :, 2]
                b = slice(N * (1 + i), N * (2 + i))
                if not reuse:
                    key = np.asarray(a, float).tobytes()
                    Hn = self._Hn.get(key)
                    if Hn is None:   # an NV's block: a function of its weights
                        Hn = 2 * (a[0] * Sn.T @ Sn + a[1] * Vn.T @ Vn + a[2] * An.T @ An
                                  + m.nv_u_reg * np.eye(N))
                        if len(self._Hn) >= 64:
                            self._Hn.clear()
                        self._Hn[key] = Hn
                    H[b, b] = Hn
                g[b] = 2 * (a[0] * Sn.T @ ns + a[1] * Vn.T @ nv + a[2] * An.T @ na)
                c += float(a[0] * ns @ ns + a[1] * nv @ nv + a[2] * na @ na)
                xu[b] = self._u_upper(float(X[i, 1]))
        # Row bounds (collision and ramp rows are set per node), in the rows' order: the
        # fixed entries (the infinite ones) come from a template, the rest are written.
        n_rows = self.C.shape[0]
        if self._lu_template is None:
            self._lu_template = np.full(n_rows, -np.inf), np.full(n_rows, np.inf)
        l, u = self._lu_template[0].copy(), self._lu_template[1].copy()
        o = 0
        f_vfull = np.concatenate([[x_e[1]], fe[:-1, 1]])
        for mi, bi in ((veh.m1_1_s, veh.b1_m_s2), (veh.m2_1_s, veh.b2_m_s2)):
            u[o:o + N] = bi + mi * f_vfull
            o += N
        l[o:o + N] = -fe[:, 1]
        u[o:o + N] = veh.v_max_m_s - fe[:, 1]
        o += N
        if self.joint:
            for i in range(K):
                fn_vfull = np.concatenate([[X[i, 1]], fn[i, :-1, 1]])
                for mi, bi in ((veh.m1_1_s, veh.b1_m_s2), (veh.m2_1_s, veh.b2_m_s2)):
                    u[o:o + N] = bi + mi * fn_vfull
                    o += N
                l[o:o + N] = -fn[i, :, 1]
                u[o:o + N] = veh.v_max_m_s - fn[i, :, 1]
                o += N
            for q, (j, i) in enumerate(m.nv_pairs):
                l[o:o + N] = st.nv_spacing[q] - (fn[j, :, 0] - fn[i, :, 0])
                o += N
        o += (2 * self.K1 + 1) * N   # collision (per NV) and ramp rows
        # Way-out rows (upper bounds set per node) and no-reversing rows.
        Cs, Ks = self._stop_coef, m.n_stop
        stop_free = (fe[:, 0][:, None] + Cs[:, 0][None, :] * fe[:, 1][:, None]
                     + Cs[:, 1][None, :] * fe[:, 2][:, None]).reshape(-1)
        o += N * Ks
        x_p = np.vstack([x_e[None, :3], fe[:-1]])  # free (s, v, a) at the periods' starts
        nr_free = (x_p[:, 1][:, None] + veh.tau_s * m.norev_phi[None, :] * x_p[:, 2][:, None]
                   ).reshape(-1)
        l[o:o + nr_free.size] = -nr_free
        o += nr_free.size
        assert o == n_rows
        # A dense CSC pattern (explicit zeros kept) so OSQP's setup is reused across solves.
        n = self.nz
        if self._P_pattern is None:   # (indices, indptr) of the dense pattern, built once
            self._P_pattern = sp.csc_matrix(np.ones((n, n))).indices, \
                np.arange(0, n * n + 1, n, dtype=np.int32)
        if not reuse:
            Hp = sp.csc_matrix((H.ravel(order="F"), *self._P_pattern), shape=(n, n),
                               copy=False)
            self._H_last = (h_key, H, Hp)
        data = MiqpData(P=Hp, q=g, c=c, A=self._Csp, l=l, u=u,
                        xl=np.full(self.nz, veh.u_min_m_s2), xu=xu,
                        binary=np.zeros(0, dtype=int))
        # ds0 (K1, N): the ego's free position minus each target-lane NV's (free or predicted).
        sn = fn[:, :, 0] if self.joint else st.nv_pred[:, :, 0]
        ds0 = fe[None, :, 0] - sn[self._in_lane_idx] if self.K1 else np.zeros((0, N))
        # Follower speeds' free responses at steps 1..N (the time-gap terms of the rows): each
        # target-lane NV's (K1, N) and the ego's (N).
        vn = fn[:, :, 1] if self.joint else st.nv_pred[:, :, 1]
        vf0 = (vn[self._in_lane_idx] if self.K1 else np.zeros((0, N)), fe[:, 1])
        return data, {"fe": fe, "fn": fn, "ds0": ds0, "vf0": vf0, "stop_free": stop_free}

    def _entry_block(self, st, ctx):
        """The entry rows (E) of ``JointMiqp`` in the condensed variables, the rows that are
        on at some period (``st.entry_need``): ``(C, e, q, p)`` with row r reading
        C[r] z >= e[r] when on (target-lane NV q[r], period p[r]; gated by the side ahead of
        q at step p+1 and the lane sequence's entry period, see ``bounds_for``)."""
        m, N = self.m, self.N
        if st.entry_need is None or not np.any(st.entry_need):
            return np.zeros((0, self.nz)), np.zeros(0), np.zeros(0, int), np.zeros(0, int)
        en = m.entry
        E, e0 = np.asarray(st.entry_E), np.asarray(st.entry_e0)
        F, f0 = en.F, en.f0
        rhs0 = en.margin + f0 - e0
        fe, fn = ctx["fe"], ctx["fn"]
        rows, e, rq, rp = [], [], [], []
        for q, i in enumerate(self.in_lane):
            for p_ in range(N):
                js = np.flatnonzero(st.entry_need[q, p_])
                if not js.size:
                    continue
                ce = np.zeros((js.size, self.nz))
                if p_ == 0:                                # x_e(0): the measurement
                    free = E[js] @ np.asarray(st.x_ego[:3], float)
                else:                                      # x_e(p) = fe[p-1] + Gam[p-1] z_e
                    ce[:, :N] = E[js] @ self.Gam[p_ - 1]
                    free = E[js] @ fe[p_ - 1]
                if p_ == 0:
                    xn = np.asarray(st.x_nv[i], float)
                elif self.joint:
                    xn = fn[i, p_ - 1]
                    c0 = N * (1 + i)
                    ce[:, c0:c0 + N] = -F[js] @ self.Gam_n[p_ - 1]
                else:
                    xn = np.asarray(st.nv_pred[i, p_ - 1], float)
                rows.append(ce)
                e.append(rhs0[js] - free + F[js] @ xn)
                rq += [q] * js.size
                rp += [p_] * js.size
        return np.vstack(rows), np.concatenate(e), np.array(rq, int), np.array(rp, int)

    def _view(self, st) -> dict:
        """Everything the search reads from the update (``MiqpUpdate``), in one place."""
        ds_lo, ds_hi = st.ds_range
        m, N = self.m, self.N
        # Leader/follower pairs of the target lane whose order excludes "ego ahead of the
        # leader and behind the follower" at step k: s_f - s_l >= d_l + d_f is impossible when
        # the pair's spacing row (joint) or fixed prediction (cv/ca) keeps s_l - s_f > -(d_l +
        # d_f) (with a margin of 1e-3 m over the solvers' tolerances).
        # The slot between them (behind the leader, ahead of the follower) needs s_l - s_f >=
        # d_l + d_f; where the pair's largest separation (the fixed prediction, or for the
        # joint prediction the reachable ds ranges: s_l - s_f = ds_f - ds_l) is shorter by
        # more than 1e-3 m, the slot is empty at that step.
        pos = {i: j for j, i in enumerate(self.in_lane)}
        order, slots = [], []
        d = np.asarray(st.d, float)
        for q, (a, b) in enumerate(m.nv_pairs):
            if a not in pos:
                continue
            ja, jb = pos[a], pos[b]
            if self.joint:
                sep = np.asarray(st.nv_spacing[q], float)
                sep_hi = ds_hi[jb] - ds_lo[ja]
            else:
                sep = sep_hi = st.nv_pred[a, :, 0] - st.nv_pred[b, :, 0]
            order.append((ja, jb, sep + d[ja] + d[jb] > 1e-3))
            empty = sep_hi + 1e-3 < d[ja] + d[jb]
            if np.any(empty):
                slots.append((ja, jb, empty))
        return {"d": d, "side_link": np.asarray(st.side_link, bool),
                "ds_lo": np.asarray(ds_lo, float), "ds_hi": np.asarray(ds_hi, float),
                "clear0": bool(st.clear0), "ul_applied": st.ul_applied, "reach": st.reach,
                "rho_lb": st.rho_lb, "mu_req": st.mu_req, "order": order, "slots": slots,
                "lane_ok": (np.ones(N + 1, bool) if st.lane_seq_ok is None
                            else np.asarray(st.lane_seq_ok, bool))}

    def _candidates(self, view):
        """Per lane-command sequence: (ul, l, mu, rho, groups, gid, r, side0) after propagation.

        r is the first step with rho = 1 (N if none).  ``groups[j]`` partitions the in-lane
        steps into runs whose side (ahead / behind) of target-lane NV j is shared: consecutive
        in-lane steps k, k+1 with ``side_link[j, k]`` cannot have different sides (see
        `JointMiqp.update`); ``gid`` (K1, N) is each step's group index (-1: not in the lane).
        ``side0`` (K1, N) holds the sides forced by the reachable ds ranges and by the order of
        the NVs (1 ahead, 0 behind, -1 free); a sequence whose sides conflict, or whose lateral
        response enters a lane the ego may not enter, is dropped."""
        m, N, K1 = self.m, self.N, self.K1
        p, reach, rho_lb = view["ul_applied"], view["reach"], view["rho_lb"]
        d, link = view["d"], view["side_link"]
        can_ahead = view["ds_hi"] >= d - FEAS_TOL
        can_behind = view["ds_lo"] <= -d + FEAS_TOL
        out = []
        link_l, ahead_l, behind_l = link.tolist(), can_ahead.tolist(), can_behind.tolist()
        # Row j of each: the sequence that switches at step j (all sequences at once).  The
        # candidates share these rows (read-only views, as the forced sides).
        UL = self._UL.get(p)
        if UL is None:   # a function of the lane command applied only
            UL = self._UL[p] = np.where(np.arange(N)[None, :] >= np.arange(N + 1)[:, None],
                                        1 - p, p).astype(float)
            UL.setflags(write=False)
        # mu_k = 1 wherever l > l_in on a period next to step k (between samples too).
        MU = (reach > m.l_in if view["mu_req"] is None else view["mu_req"]).astype(float)
        # rho_k = 1 iff l(j) >= l_clear for every j >= k (a suffix); R: each sequence's first
        # step with rho = 1.  A function of the lateral roll-outs alone, which repeat while the
        # ego's lateral state does: kept per distinct roll-out.
        key = reach.tobytes()
        got = self._RHO.get(key)
        if got is None:
            RHO = np.flip(np.cumprod(np.flip(reach >= m.l_clear, axis=1), axis=1), axis=1
                          ).astype(float)
            RHO.setflags(write=False)
            if len(self._RHO) >= RHO_MEMO_MAX:
                self._RHO.clear()
            got = self._RHO[key] = (RHO, (N - RHO.sum(axis=1)).tolist())
        RHO, R = got
        MU.setflags(write=False)
        # surely past the ramp end but not clear of the ramp: infeasible
        rho_bad = np.any(RHO < rho_lb, axis=1).tolist()
        lane_ok = np.asarray(view["lane_ok"]).tolist()
        # The groups and the forced sides depend on a sequence's mu only: computed once per
        # distinct mu row (sequences that never reach the band share the empty one).
        by_mu: dict = {}
        for j in range(N + 1):
            if not lane_ok[j] or rho_bad[j]:
                continue  # the body would enter the left lane / past the ramp end, not clear
            ul, l, mu, rho = UL[j], reach[j], MU[j], RHO[j]
            r = int(R[j])
            key = mu.tobytes()
            if key in by_mu:
                groups, gid, side0 = by_mu[key]
                if side0 is not None:
                    out.append((ul, l, mu, rho, groups, gid, r, side0))
                continue
            groups, gid = [], self._unset.copy()
            mu_l = mu.tolist()
            for q in range(K1):
                gq, k, link_q = [], 0, link_l[q]
                while k < N:
                    if mu_l[k]:
                        k0 = k
                        k += 1
                        while k < N and mu_l[k] and link_q[k - 1]:
                            k += 1
                        gid[q, k0:k] = len(gq)
                        gq.append((k0, k))
                    else:
                        k += 1
                groups.append(gq)
            side0 = self._unset.copy()
            ok = True
            for q in range(K1):
                for k0, k1 in groups[q]:
                    a, b = all(ahead_l[q][k0:k1]), all(behind_l[q][k0:k1])
                    if not (a or b):
                        ok = False
                        break
                    if a != b:
                        side0[q, k0:k1] = 1 if a else 0
                if not ok:
                    break
            if ok:
                side0 = self._propagate(side0, groups, gid, view["order"], view["slots"])
            if ok and side0 is not None:
                side0.setflags(write=False)
            by_mu[key] = (groups, gid, side0 if ok else None)
            if ok and side0 is not None:
                out.append((ul, l, mu, rho, groups, gid, r, side0))
        return out

    def lane_consts(self, cands, pre) -> list[float]:
        """The costs each lane-command sequence of ``cands`` (:meth:`_candidates`) fixes:
        q_l w (l - l_ref)^2 summed over its lateral reach, plus the lane-change cost
        q_dul (ul_0 - pre)^2 (``pre``: the lane command applied).  All sequences at once; each
        row's sum is the same reduction as one sequence's alone."""
        if not cands:
            return []
        p, w = self.m.p, self.m._ego_w
        lane = np.sum(w[None, :] * p.q_l * (np.array([c[1] for c in cands]) - p.l_ref) ** 2,
                      axis=1)
        return [float(lane[i] + p.q_dul * (c[0][0] - pre) ** 2) for i, c in enumerate(cands)]

    @staticmethod
    def _propagate(side, groups, gid, order, slots=()):
        """Close the fixed sides under the target lane's order: for a leader a and its
        follower b at a step where their spacing forbids it (``order``), the ego cannot be
        ahead of a and behind b: ahead of a implies ahead of b, behind b implies behind a; at a
        step where the slot between them is empty (``slots``), the ego cannot be behind a and
        ahead of b: behind a implies behind b, ahead of b implies ahead of a (each implied side
        fixed on its whole group).  A copy; None on a conflict (no slot left).  (Integer
        logic on Python lists: the loops read single entries, which numpy indexing makes
        slow.)"""
        if not order and not slots:
            return side.copy()
        S, G = side.tolist(), gid.tolist()

        def fix(q, k, val):
            """Fix NV q's side to val on the group of step k; False on a conflict."""
            k0, k1 = groups[q][G[q][k]]
            row = S[q]
            if (1 - val) in row[k0:k1]:
                return False
            row[k0:k1] = [val] * (k1 - k0)
            return True

        # The steps each rule looks at: the pair's flagged steps where a is in the lane.
        rules_order = [(a, b, [k for k, f in enumerate(valid.tolist()) if f and G[a][k] >= 0])
                       for a, b, valid in order]
        rules_slot = [(a, b, [k for k, f in enumerate(empty.tolist()) if f and G[a][k] >= 0])
                      for a, b, empty in slots]
        changed = True
        while changed:
            changed = False
            for a, b, ks in rules_order:
                Sa, Sb = S[a], S[b]
                for k in ks:
                    sa, sb = Sa[k], Sb[k]
                    if sa == 1 and sb == 0:
                        return None
                    if (sa == 1 and sb < 0) or (sb == 0 and sa < 0):
                        q, val = (b, 1) if sa == 1 else (a, 0)
                        if not fix(q, k, val):
                            return None
                        changed = True
            for a, b, ks in rules_slot:
                Sa, Sb = S[a], S[b]
                for k in ks:
                    sa, sb = Sa[k], Sb[k]
                    if sa == 0 and sb == 1:
                        return None
                    if (sa == 0 and sb < 0) or (sb == 1 and sa < 0):
                        q, val = (b, 0) if sa == 0 else (a, 1)
                        if not fix(q, k, val):
                            return None
                        changed = True
        return np.array(S, dtype=side.dtype).reshape(side.shape)

    def _assemble(self, st, z, ul, mu, rho, beta) -> np.ndarray:
        m, N, K = self.m, self.N, self.K
        sl = m._slices
        x = np.zeros(m.num_vars)
        ua = z[:N]
        xe = np.empty((N + 1, 5))
        xe[0] = st.x_ego
        Ad, Bd = m.models.Ad, m.models.Bd
        for k in range(N):
            xe[k + 1] = Ad @ xe[k] + Bd @ np.array([ua[k], ul[k]])
        xn = np.empty((K, N + 1, 3))
        xn[:, 0] = st.x_nv
        if self.joint:
            un = z[N:].reshape(K, N)
            for k in range(N):
                xn[:, k + 1] = xn[:, k] @ m.models.Ad_nv.T + un[:, k, None] * m.models.Bd_nv[:, 0]
            x[sl["un"]] = un.reshape(-1)
        else:
            xn[:, 1:] = st.nv_pred
        x[sl["xe"]] = xe.T.reshape(-1)
        m.set_nv_states(x, xn)
        x[sl["ua"]] = ua
        x[sl["ul"]] = ul
        x[sl["beta"]] = beta.reshape(-1)
        x[sl["mu"]] = mu
        x[sl["rho"]] = rho
        return x

    def _checker(self, data_full: MiqpData | None):
        """(max-violation-ok, cost) functions of a full decision vector: through the extracted
        matrix form if given, else through the program's own bindings (no extraction)."""
        if data_full is not None:
            return (lambda x: data_full.max_violation(x) <= FEAS_TOL), data_full.objective
        if self._leaf_check is None:
            self._leaf_check = program_checker(self.m.prog, FEAS_TOL)
        return self._leaf_check

    def bound(self, update) -> "BoundMergeBnb":
        """This solver for one :class:`~aimpc_drake.formulations.joint_miqp.MiqpUpdate` of its
        program: what ``solvers.solve(prog, backend="bnb", structured=...)`` takes."""
        return BoundMergeBnb(self, update)

    def solve_update(self, st, data_full: MiqpData | None, time_limit_s=None, x0=None):
        """Solve the program as set by the update ``st``; ``(x, cost, status, nodes, bound,
        detail)`` like the generic branch-and-bound."""
        t_start = time.perf_counter()
        m, N = self.m, self.N
        view = self._view(st)
        feasible, objective = self._checker(data_full)
        qd, ctx = self._qp_data(st)
        # Entry rows (JointMiqp's (E)): appended to the node QPs' rows, on per node.
        C_ent, e_ent, ent_q, ent_p = self._entry_block(st, ctx)
        n_base = qd.A.shape[0]
        r_ent = slice(n_base, n_base + e_ent.size)
        if e_ent.size:
            qd = dataclasses.replace(
                qd, A=sp.csc_matrix(np.vstack([self.C, C_ent])),
                l=np.concatenate([qd.l, np.full(e_ent.size, -np.inf)]),
                u=np.concatenate([qd.u, np.full(e_ent.size, np.inf)]))
        entry = (np.zeros((N + 1, N), bool) if st.entry is None
                 else np.asarray(st.entry, bool))
        pre_ul = st.ul_applied

        def entry_of(ul):
            """The entry periods (N,) of the lane sequence ``ul`` (its row of ``st.entry``)."""
            sw = np.flatnonzero(np.asarray(ul) != pre_ul)
            return entry[int(sw[0]) if sw.size else N]

        entry_memo: dict = {}   # candidate index -> entry_of(its ul)

        def entry_act(ent, side):
            """(K1, N): the entry rows on for a sequence's entry periods and the sides."""
            return ent[None, :] & (side == 1)

        qp = QP_ENGINES[self.qp_engine](qd, self._cache)
        L0, U0 = qp.L.copy(), qp.U.copy()
        d, ds0 = view["d"], ctx["ds0"]
        # Collision rows z-offsets per target-lane NV j: ahead Cc_j z >= d_j - ds0_j, behind
        # -Cc_j z >= d_j + ds0_j (rows [ahead_0; behind_0; ahead_1; ...]).
        tg_n, tg_e = ((self.time_gap * ctx["vf0"][0], self.time_gap * ctx["vf0"][1])
                      if self.time_gap > 0 else (np.zeros((self.K1, N)), np.zeros(N)))
        e_coll = np.concatenate([np.concatenate([d[q] - ds0[q] + tg_n[q], d[q] + ds0[q] + tg_e])
                                 for q in range(self.K1)]) if self.K1 else np.zeros(0)
        C_coll = self.C_coll
        fe_s = ctx["fe"][:, 0]
        stop_ub = m.stop_ub() - ctx["stop_free"]
        clear0 = view["clear0"]
        rho_prev0 = 1.0 if clear0 else 0.0
        empty = np.zeros(0)
        nodes = 0
        n_unverified = 0
        deadline = None if time_limit_s is None else t_start + float(time_limit_s)
        qp_memo: dict = {}
        ramp_memo: dict = {}

        def bounds_for(r, side, ent_on=None):
            """Row bounds of the node QP: ramp rows from r (first step with rho = 1), the
            collision family of each step's fixed side (side: 1 ahead, 0 behind, -1 free), the
            entry rows on in ``ent_on`` (K1, N)."""
            L, U = L0.copy(), U0.copy()
            ramp = ramp_memo.get(r)
            if ramp is None:   # the ramp rows' bounds depend on r only
                # Row j bounds s(j+1) unless the ego is clear at step j (JointMiqp's ramp rows).
                rho_prev = np.concatenate([[rho_prev0], (np.arange(N - 1) >= r).astype(float)])
                ramp = ramp_memo[r] = (
                    np.where(rho_prev > 0.5, np.inf, m.s_end - fe_s),
                    np.where(np.repeat(np.arange(N) >= r, m.n_stop), np.inf, stop_ub))
            U[self.r_ramp], U[self.r_stop] = ramp
            # Rows [ahead_0; behind_0; ahead_1; ...]: on where the step's side is fixed to it.
            act = (side[:, None, :] == self._side_vals).reshape(-1)
            L[self.r_coll] = np.where(act, e_coll, -np.inf)
            if e_ent.size:
                on = (np.zeros(e_ent.size, bool) if ent_on is None else ent_on[ent_q, ent_p])
                L[r_ent] = np.where(on, e_ent, -np.inf)
            return L, U

        infeasible_nodes: list = []  # (r, fixed-side mask, sides) of nodes proven infeasible
        no_entry = np.zeros((self.K1, N), bool)   # no entry row on (read, never written)
        no_entry.setflags(write=False)
        no_entry_b = no_entry.tobytes()

        def dominated(r, side, on):
            """A node is infeasible if a proven-infeasible node has r' <= r, a subset of its
            fixed sides and of its entry rows (a larger r only adds ramp rows, a fixed side and
            an entry row only add rows)."""
            if not infeasible_nodes:
                return False
            fixed = side >= 0
            for r1, f1, s1, on1 in infeasible_nodes:
                if (r1 <= r and np.all(fixed[f1]) and np.array_equal(side[f1], s1[f1])
                        and np.all(on[on1])):
                    return True
            return False

        def node_qp(r, side, ent=None):
            """(kind, z, lb) of the node QP, memoised: sequences with the same r, the same
            fixed sides and the same entry rows on share it; nodes dominated by an infeasible
            one are not solved."""
            nonlocal nodes
            if e_ent.size and ent is not None:
                on = entry_act(ent, side)
                on_b = on.tobytes()
            else:   # no entry rows, or none on
                on, on_b = no_entry, no_entry_b
            key = (r, side.tobytes(), on_b)
            if key not in qp_memo:
                if dominated(r, side, on):
                    return "infeasible", None, np.inf
                nodes += 1
                qp.L, qp.U = bounds_for(r, side, on)
                kind, z, _, lb = qp.solve(empty, empty)
                qp_memo[key] = (kind, z, lb)
                if kind == "infeasible":
                    infeasible_nodes.append((r, side >= 0, side.copy(), on))
            return qp_memo[key]

        def tight(r, side, ent=None):
            qp.m_.update_settings(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000)
            try:
                on = (entry_act(ent, side) if (ent is not None and e_ent.size) else None)
                qp.L, qp.U = bounds_for(r, side, on)
                return qp.solve(empty, empty)
            finally:
                qp.m_.update_settings(eps_abs=OSQP_SETTINGS["eps_abs"],
                                      eps_rel=OSQP_SETTINGS["eps_rel"],
                                      max_iter=OSQP_SETTINGS["max_iter"])

        cands = self._candidates(view)
        pre = view["ul_applied"]

        consts = self.lane_consts(cands, pre)

        # Root bound: the collision-free relaxation of the smallest r bounds every sequence (a
        # larger r only adds rows); each sequence's own relaxation is solved when it is popped.
        # Open nodes: (lower bound, tie, sequence index, side (N,), z of the QP whose bound
        # this is, or None when the node's own QP is still to be solved).
        tie = itertools.count()
        heap = []
        timed_out = False
        if cands:
            r0 = min(c[6] for c in cands)
            kind0, z0, lb0 = node_qp(r0, np.full((self.K1, N), -1, dtype=int))
            if kind0 == "unbounded":
                return None
            if kind0 == "error":
                n_unverified += 1
                lb0 = -np.inf
            if kind0 != "infeasible":
                for i, c in enumerate(cands):
                    own = c[6] == r0 and not np.any(c[7] >= 0) and z0 is not None
                    heapq.heappush(heap, (lb0 + consts[i], next(tie), i, c[7],
                                          z0 if own else None))

        inc_cost, inc_x = np.inf, None
        unresolved = np.inf  # bound of nodes that could be neither solved nor pruned
        leaves = []  # [lower bound, r, side, const] of the leaves accepted
        n_direct = n_branch = 0
        tol_feas = 0.5 * FEAS_TOL

        def accept(z, ul, mu, rho, beta, lb_leaf, r, side, const):
            nonlocal inc_cost, inc_x
            x = self._assemble(st, z, ul, mu, rho, beta)
            if not feasible(x):
                return False
            cost = objective(x)
            leaves.append([lb_leaf, r, side, const, entry_of(ul)])
            if cost < inc_cost:
                inc_cost, inc_x = cost, x
            return True

        while heap:
            if deadline is not None and time.perf_counter() > deadline:
                timed_out = True
                break
            lb_i, _, i, side, z = heap[0]
            if lb_i >= inc_cost - REL_GAP * max(1.0, abs(inc_cost)):
                break
            heapq.heappop(heap)
            ul, l, mu, rho, groups, gid, r, _ = cands[i]
            const = consts[i]
            ent = entry_memo.get(i)
            if ent is None:
                ent = entry_memo[i] = entry_of(ul)
            if z is None:  # solve this node's QP; re-queue it under its own bound
                kind, z, lb = node_qp(r, side, ent)
                if kind in ("infeasible",):
                    continue
                if kind in ("unbounded", "error"):
                    n_unverified += 1
                    unresolved = min(unresolved, lb_i)
                    continue
                heapq.heappush(heap, (max(lb_i, lb + const), next(tie), i, side, z))
                continue
            # Which groups (of which target-lane NV) does z leave on no single side?
            g = (C_coll @ z - e_coll).reshape(self.K1, 2, N)
            if e_ent.size:  # an entry row of the sequence belongs to its step's ahead side
                on = ent[ent_p]
                np.minimum.at(g[:, 0, :], (ent_q[on], ent_p[on]), (C_ent[on] @ z - e_ent[on]))
            beta, worst, pick = group_sides(g, groups, side, tol_feas)
            if pick is None:  # z keeps one side per group: the node's optimum
                if accept(z, ul, mu, rho, beta, lb_i, r, side, const):
                    n_direct += 1
                    continue
                kind, z2, _, lb2 = tight(r, side, ent)
                if z2 is not None and accept(z2, ul, mu, rho, beta, max(lb_i, lb2 + const), r,
                                             side, const):
                    continue
                n_unverified += 1
                unresolved = min(unresolved, lb_i)
                continue
            # Branch on the side of the worst group, i.e. split the slots (which gap of the
            # target lane the ego takes) in two; the order of the NVs fixes the implied sides.
            n_branch += 1
            q, k0, k1 = pick
            for val in (1, 0):
                child = side.copy()
                child[q, k0:k1] = val
                child = self._propagate(child, groups, gid, view["order"], view["slots"])
                if child is not None:
                    heapq.heappush(heap, (lb_i, next(tie), i, child, None))

        def bound_now():
            return min([unresolved, inc_cost] + [h[0] for h in heap] + [f[0] for f in leaves])

        bound = bound_now()
        tol = REL_GAP * max(1.0, abs(inc_cost))
        if inc_x is not None and not timed_out and inc_cost - bound > 0.5 * tol:
            # OSQP's dual vector at 1e-6 accuracy can leave the gap above REL_GAP: tighten the
            # dual bounds of the leaves that hold the bound down (their points stay as found).
            for f in leaves:
                if f[0] < inc_cost - 0.5 * tol:
                    kind, _, _, lb2 = tight(f[1], f[2], f[4])
                    f[0] = max(f[0], (lb2 + f[3]) if kind != "error" else -np.inf)
                    if kind == "infeasible":  # cannot be: the leaf had a feasible point
                        f[0] = -np.inf
            bound = bound_now()
        n_groups = max((sum(map(len, c[4])) for c in cands), default=0)
        detail = (f"structured bnb: {len(cands)} lane sequences, "
                  f"{nodes} QPs, {n_branch} side branchings (up to {n_groups} side groups), "
                  f"{n_direct} leaves"
                  + (f", {n_unverified} node QPs failed/unverified" if n_unverified else ""))
        return search_outcome(inc_x, inc_cost, nodes, bound, detail, timed_out, n_unverified)




def group_sides(g: np.ndarray, groups, side: np.ndarray, tol_feas: float):
    """The sides a node's point ``z`` keeps, from its collision rows' values ``g`` (shape
    (K1, 2, N): ahead, behind; >= 0 where that side's row holds): ``(beta, worst, pick)`` with
    beta the ego-ahead indicators (a fixed side as fixed; a free group on the side whose rows
    all hold within ``tol_feas``) and pick = (q, k0, k1) the free group that holds on neither
    side with the largest violation ``worst`` of its better side (None if every group holds)."""
    K1, _, N = g.shape
    beta = np.zeros((K1, N))
    worst, pick = 0.0, None
    for q in range(K1):
        ga, gb = g[q, 0], g[q, 1]
        for k0, k1 in groups[q]:
            s0 = side[q, k0]
            if s0 >= 0:
                beta[q, k0:k1] = s0
                continue
            va = max(0.0, -float(ga[k0:k1].min()))
            vb = max(0.0, -float(gb[k0:k1].min()))
            if va <= tol_feas:
                beta[q, k0:k1] = 1.0
            elif vb <= tol_feas:
                beta[q, k0:k1] = 0.0
            else:
                v = min(va, vb)
                if pick is None or v > worst:
                    worst, pick = v, (q, k0, k1)
    return beta, worst, pick

def search_outcome(inc_x, inc_cost: float, nodes: int, bound: float, detail: str,
                   timed_out: bool, n_unverified: int):
    """A finished search's ``(x, cost, status, nodes, bound, detail)``: the status rule of every
    structured search (this module's and :mod:`.contingency_bnb`'s).  ``optimal`` only within
    ``REL_GAP`` of the proven bound (a gap up to ``MAX_UNRESOLVED_GAP`` is reported as a
    warning), ``infeasible`` only when no node failed, else ``error``; at the time limit the
    incumbent (if any) with the bound found so far."""
    if timed_out:
        st_ = "time_limit_incumbent" if inc_x is not None else "time_limit_no_incumbent"
        return inc_x, inc_cost, st_, nodes, bound, detail + "; time limit"
    if inc_x is None:
        if n_unverified:
            return None, np.inf, "error", nodes, -np.inf, detail
        return None, np.inf, "infeasible", nodes, np.inf, detail
    gap = max(0.0, (inc_cost - bound) / max(1.0, abs(inc_cost)))
    if gap > MAX_UNRESOLVED_GAP:
        # Nodes that could be neither solved nor pruned hold the bound down: the incumbent
        # is feasible but not proven, so it is not claimed (as in the generic tree).
        return (None, np.inf, "error", nodes, bound,
                detail + f"; unresolved gap {gap:.2g} (best feasible cost {inc_cost:.9g})")
    if gap > REL_GAP:
        detail += f"; WARNING: unresolved gap {gap:.2g}"
    return inc_x, inc_cost, "optimal", nodes, bound, detail


class BoundMergeBnb:
    """A :class:`StructuredMergeBnb` with the update it solves: the seam's ``structured``
    handler, ``handler(data, time_limit_s, x0) -> (x, cost, status, nodes, bound, detail)``."""

    def __init__(self, solver: StructuredMergeBnb, update):
        self.solver, self.update = solver, update
        self.prog = solver.m.prog

    def __call__(self, data_full: MiqpData | None, time_limit_s=None, x0=None):
        return self.solver.solve_update(self.update, data_full, time_limit_s, x0)
