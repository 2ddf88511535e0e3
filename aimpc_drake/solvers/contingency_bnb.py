"""Exact structured branch-and-bound for the contingency MIQP (the ``bnb`` backend's path for
:class:`~aimpc_drake.formulations.contingency.ContingencyMiqp`).

The program is H joint MIQPs (branches) coupled only through the ego's first
``shared_steps`` inputs.  The search is the one of :mod:`aimpc_drake.solvers.merge_bnb`, run in
the product space of the branches; it uses that module's per-branch pieces (condensed QP data,
lane-sequence candidates with their propagated binaries and side groups, the slot
propagation, the assembly of a point) unchanged:

1. **Nodes.**  A node fixes, for every branch h, a lane sequence c_h (with its mu, rho and side
   groups, merge_bnb 1-3) and the sides fixed so far.  Only tuples whose sequences agree on the
   first ``shared_steps`` lane commands are nodes (the binary part of non-anticipativity): the
   sequences fall into classes by those commands (a switch at step j < S, or none before S),
   and each class is searched on its own, so no branch's leaves of a class that another
   branch lacks are ever made.
2. **Decoupled bound.**  Dropping the coupling rows splits the problem: the sum over branches
   of p_h times branch h's own bound is a lower bound of every node below a tuple.  Per branch
   and class, a stream produces the branch's leaves in nondecreasing bound by its own
   best-first search (one QP memo per branch); tuples are generated lazily in the order of
   the decoupled bounds (a best-first walk over the streams), and a tuple waiting for a leaf
   not made yet is queued under its stream's least open bound (no later leaf is better),
   stepping that stream one node at a time, so a stream runs only as far as some tuple could
   still beat the incumbent.
3. **Coupling gap.**  Before its coupled QP a tuple is queued under a tighter bound: a leaf's
   own QP (point x_h, rigorous dual bound b_h) gives p_h J_h(z) >= b_h + p_h/2 (z - x_h)' P_h
   (z - x_h) on the leaf's region (the Lagrangian at the bound's multipliers is that quadratic:
   the bound cancels its gradient at x_h through the commands' finite bounds, merge_bnb 4), and the shared inputs w = z_h[:S] are the same in
   every branch, so the tuple's coupled value is at least sum_h b_h + min_w sum_h p_h/2
   (w - x_h[:S])' M_h (w - x_h[:S]), M_h the Schur complement of P_h on the first S commands
   (a closed form).  Tuples whose branches pull the shared inputs apart are pruned there.
4. **Coupled node QP.**  A node's bound is the QP over all branches' condensed commands
   (block-diagonal Hessian p_h H_h, each branch's rows with the collision family of its fixed
   sides only, and the equality rows u_a,h(k) = u_a,0(k), k < shared_steps); its bound comes
   from the QP engine's multipliers through the rigorous dual-bound formula, as in merge_bnb,
   and is a relaxation of the node (free sides relaxed).  Best-bound search with lazy
   evaluation: a node enters the queue under its parent's bound and is solved when popped.
   A coupled QP proven infeasible keeps its verified Farkas certificate (``DaqpQP.keep_cert``);
   a later tuple's rows are tested against the certificates first (the same rigorous test,
   ``DaqpQP.proves_infeasible``), and a tuple one of them proves infeasible is not solved
   (an infeasibility that rests on two branches' regions holds whatever the third's).
5. **Branching and leaves.**  A node whose QP point keeps every group of every branch on one
   side is solved (that point is optimal for the node); otherwise the group violated most, over
   all branches, is split (ahead / behind) and the slot order propagated in that branch.
   Fixed hypotheses fix their NV's commands by the QP's variable bounds (u_l = u_u).  A tuple
   whose branches' own leaf points already share the shared inputs skips the coupled QP (that
   point is feasible for it and attains the decoupled bound); without a target NV the
   branches are one program (the same update), searched once and its leaves scaled by p_h.
6. **Status.**  As merge_bnb: ``optimal`` means the incumbent is within ``REL_GAP`` of the proven
   bound (the minimum over open nodes, not yet generated tuples, unresolved nodes and the
   leaves' dual bounds); ``infeasible`` that every tuple is proven infeasible (a branch whose
   own QP is infeasible for a sequence drops that sequence for every tuple); a time limit
   returns the incumbent or none.  Every point is assembled into the composite decision vector
   and checked against the composite program's own constraints (violation <= FEAS_TOL).

Why this search: each branch alone with its shared inputs free is exactly the joint problem, and
sum_h p_h V_h* (non-anticipativity relaxed) bounds the coupled optimum; the product space
keeps that bound at the top and tightens it with the coupled QP only where the per-branch
bounds cannot prune, so the search reduces to merge_bnb's when the branches agree.
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np
import scipy.sparse as sp

from .bnb import FEAS_TOL, REL_GAP
from .extract import MiqpData, program_checker
from .merge_bnb import (DEFAULT_QP_ENGINE, QP_ENGINES, StructuredMergeBnb, group_sides,
                        search_outcome)


class StructuredContingencyBnb:
    """Exact structured B&B for one ContingencyMiqp (see the module docstring)."""

    def __init__(self, cmiqp, qp_engine: str = DEFAULT_QP_ENGINE):
        self.cm = cm = cmiqp
        self.qp_engine = qp_engine
        self.subs = [StructuredMergeBnb(b, qp_engine) for b in cm.branches]
        self.H = len(self.subs)
        sub = self.subs[0]
        self.N, self.nz, self.S = sub.N, sub.nz, cm.shared_steps
        # Rows whose bounds are infinite at every node are left out of the node QPs: the
        # way-out rows of the steps after ``ego_mpc.way_out_steps`` (JointMiqp.stop_ub).  The
        # point is still checked against every row of the program.
        keep = np.ones(sub.C.shape[0], bool)
        m0 = cm.branches[0]
        keep[sub.r_stop.start + m0.p.way_out_steps * m0.n_stop:sub.r_stop.stop] = False
        self.keep = keep
        self.m_rows = int(keep.sum())
        self._A_keep = [sp.csc_matrix(s_._Csp[keep]) for s_ in self.subs]
        nz, H, S = self.nz, self.H, self.S
        eq = np.zeros(((H - 1) * S, H * nz))
        for h in range(1, H):
            for k in range(S):
                eq[(h - 1) * S + k, h * nz + k] = 1.0
                eq[(h - 1) * S + k, k] = -1.0
        self.n_eq = eq.shape[0]
        self.C = sp.csc_matrix(sp.vstack([sp.block_diag(self._A_keep),
                                          sp.csc_matrix(eq)]))
        self._cache: dict = {}
        self._sub_cache = [dict() for _ in self.subs]
        self._leaf_check = None  # the program's (feasible, objective), its bindings read once
        # Tests only: a list that collects, per coupled QP, the bound its tuple was queued
        # under and the QP's own bound, and the rows of every tuple an earlier certificate
        # proved infeasible (tests/solvers/test_contingency_bnb.py checks both rules).
        self.audit = None
        self._schur: dict = {}   # Schur complements of the branches' Hessians (coupling gap)

    def bound(self, update) -> "BoundContingencyBnb":
        """This solver for one ContingencyUpdate of its program (the seam's ``structured``)."""
        return BoundContingencyBnb(self, update)

    def _checker(self, data_full):
        if data_full is not None:
            return (lambda x: data_full.max_violation(x) <= FEAS_TOL), data_full.objective
        if self._leaf_check is None:
            self._leaf_check = program_checker(self.cm.prog, FEAS_TOL)
        return self._leaf_check

    # ------------------------------------------------------------------ per branch
    def _branch(self, h, st, u_fixed, target):
        """Branch h's condensed QP data (the fixed NV's commands bounded), search view,
        candidates, lane costs and the pieces of its node bounds."""
        sub, m, N = self.subs[h], self.cm.branches[h], self.N
        qd, ctx = sub._qp_data(st)
        xl, xu = qd.xl.copy(), qd.xu.copy()
        if u_fixed is not None:
            b = slice(N * (1 + target), N * (2 + target))
            xl[b] = xu[b] = u_fixed
        keep, l_full, u_full = self.keep, qd.l, qd.u
        # The branch's entry rows (JointMiqp's (E), merge_bnb._entry_block) after its kept rows.
        C_ent, e_ent, ent_q, ent_p = sub._entry_block(st, ctx)
        n_e = e_ent.size
        A_h = (self._A_keep[h] if not n_e else
               sp.csc_matrix(sp.vstack([self._A_keep[h], sp.csc_matrix(C_ent)])))
        qd = MiqpData(P=qd.P, q=qd.q, c=qd.c, A=A_h,
                      l=np.concatenate([qd.l[keep], np.full(n_e, -np.inf)]),
                      u=np.concatenate([qd.u[keep], np.full(n_e, np.inf)]),
                      xl=xl, xu=xu, binary=qd.binary)
        entry = (np.zeros((N + 1, N), bool) if st.entry is None
                 else np.asarray(st.entry, bool))
        view = sub._view(st)
        cands = sub._candidates(view)
        pre = view["ul_applied"]
        consts = sub.lane_consts(cands, pre)
        d, ds0 = view["d"], ctx["ds0"]
        K1 = sub.K1
        if sub.time_gap > 0:
            tg_n, tg_e = sub.time_gap * ctx["vf0"][0], sub.time_gap * ctx["vf0"][1]
        else:
            tg_n, tg_e = np.zeros((K1, N)), np.zeros(N)
        e_coll = (np.concatenate([np.concatenate([d[q] - ds0[q] + tg_n[q], d[q] + ds0[q] + tg_e])
                                  for q in range(K1)]) if K1 else np.zeros(0))
        rho_prev0 = 1.0 if view["clear0"] else 0.0
        ents = []
        for c in cands:  # each sequence's entry periods (its row of st.entry)
            sw = np.flatnonzero(np.asarray(c[0]) != pre)
            ents.append(entry[int(sw[0]) if sw.size else N])
        return dict(qd=qd, l_full=l_full, u_full=u_full, view=view, cands=cands, consts=consts,
                    e_coll=e_coll, C_ent=C_ent, e_ent=e_ent, ent_q=ent_q, ent_p=ent_p,
                    ents=ents, m_b=self.m_rows + n_e,
                    fe_s=ctx["fe"][:, 0], stop_ub=m.stop_ub() - ctx["stop_free"],
                    rho_prev0=rho_prev0, ramp={}, st=st)

    def _rows(self, h, B, r, side, i=None):
        """Branch h's row bounds (its rows of C only) for lane-sequence r and sides ``side``
        (merge_bnb's node bounds: ramp and way-out rows from r, the fixed sides' collision
        rows, and the entry rows of candidate ``i``'s entry periods on its sides ahead)."""
        sub, m, N = self.subs[h], self.cm.branches[h], self.N
        L, U = B["l_full"].copy(), B["u_full"].copy()
        ramp = B["ramp"].get(r)
        if ramp is None:
            rho_prev = np.concatenate([[B["rho_prev0"]], (np.arange(N - 1) >= r).astype(float)])
            ramp = B["ramp"][r] = (
                np.where(rho_prev > 0.5, np.inf, m.s_end - B["fe_s"]),
                np.where(np.repeat(np.arange(N) >= r, m.n_stop), np.inf, B["stop_ub"]))
        U[sub.r_ramp], U[sub.r_stop] = ramp
        if sub.K1:
            act = np.concatenate([np.concatenate([sq == 1, sq == 0]) for sq in side])
            L[sub.r_coll] = np.where(act, B["e_coll"], -np.inf)
        e_ent = B["e_ent"]
        Le = np.full(e_ent.size, -np.inf)
        if e_ent.size and i is not None:
            on = self.entry_on(B, i, side)[B["ent_q"], B["ent_p"]]
            Le = np.where(on, e_ent, -np.inf)
        return (np.concatenate([L[self.keep], Le]),
                np.concatenate([U[self.keep], np.full(e_ent.size, np.inf)]))

    @staticmethod
    def entry_on(B, i, side):
        """(K1, N): the entry rows on for candidate i and the sides (ahead at step p+1)."""
        return B["ents"][i][None, :] & (np.asarray(side) == 1)

    @staticmethod
    def entry_slack(B, i, g, z):
        """Fold candidate i's entry rows into the ahead family of ``g`` (K1, 2, N) in place
        (merge_bnb: an entry row belongs to its step's ahead side)."""
        if B["e_ent"].size:
            on = B["ents"][i][B["ent_p"]]
            np.minimum.at(g[:, 0, :], (B["ent_q"][on], B["ent_p"][on]),
                          B["C_ent"][on] @ z - B["e_ent"][on])
        return g

    # ------------------------------------------------------------------ the search
    def solve_update(self, cu, data_full, time_limit_s=None, x0=None):
        t_start = time.perf_counter()
        deadline = None if time_limit_s is None else t_start + float(time_limit_s)
        H, N, nz, S, cm = self.H, self.N, self.nz, self.S, self.cm
        feasible, _ = self._checker(data_full)
        p = np.asarray(cu.belief, float)
        # Without a target NV every branch is the same joint program (the same update): it is
        # searched once, and its leaves stand for every branch's.
        mirror = cu.target < 0
        Bs = []
        for h in range(H):
            if mirror and h > 0:
                Bs.append(Bs[0])
                continue
            fixed = cu.target >= 0 and np.all(np.isfinite(cu.nv_u[h]))
            Bs.append(self._branch(h, cu.branches[h], cu.nv_u[h] if fixed else None,
                                   cu.target))
        engine = QP_ENGINES[self.qp_engine]
        empty = np.zeros(0)

        # Per-branch QPs (decoupled bounds) and the coupled QP.
        sq = [engine(B["qd"], self._sub_cache[h]) for h, B in enumerate(Bs)]
        m_b = self.m_rows
        # The block-diagonal Hessian as a dense CSC pattern (explicit zeros kept), as
        # merge_bnb's: the QP engine works on it densely.
        n_all = H * nz
        Hd = np.zeros((n_all, n_all))
        for h, B in enumerate(Bs):
            Hd[h * nz:(h + 1) * nz, h * nz:(h + 1) * nz] = p[h] * B["qd"].P.toarray()
        P = sp.csc_matrix((Hd.ravel(order="F"), np.tile(np.arange(n_all), n_all),
                           np.arange(0, n_all * n_all + 1, n_all)), shape=(n_all, n_all))
        cq = np.concatenate([p[h] * B["qd"].q for h, B in enumerate(Bs)])
        cc = float(sum(p[h] * B["qd"].c for h, B in enumerate(Bs)))
        L_all = np.concatenate([B["qd"].l for B in Bs] + [np.zeros(self.n_eq)])
        U_all = np.concatenate([B["qd"].u for B in Bs] + [np.zeros(self.n_eq)])
        A_c = self.C
        if any(B["e_ent"].size for B in Bs):  # the branches' entry rows: a per-solve matrix
            eq = self.C[H * m_b:]
            A_c = sp.csc_matrix(sp.vstack([sp.block_diag([B["qd"].A for B in Bs]), eq]))
        m_all = sum(B["m_b"] for B in Bs)
        data_c = MiqpData(P=P, q=cq, c=cc, A=A_c, l=L_all, u=U_all,
                          xl=np.concatenate([B["qd"].xl for B in Bs]),
                          xu=np.concatenate([B["qd"].xu for B in Bs]),
                          binary=np.zeros(0, dtype=int))
        qc = engine(data_c, self._cache)
        certs = _CertPool(qc) if hasattr(qc, "proves_infeasible") else None
        if certs is not None:
            qc.keep_cert = True
        Lb0, Ub0 = qc.L[m_all + self.n_eq:].copy(), qc.U[m_all + self.n_eq:].copy()
        eq0 = np.zeros(self.n_eq)

        st_ = dict(nodes=0, n_unverified=0, n_tuples=0, n_branch=0, n_skipped=0,
                   n_cert_reused=0)
        qp_memo: dict = {}
        inc = dict(cost=np.inf, x=None)
        tol_feas = 0.5 * FEAS_TOL

        def coupled(idx, sides):
            key = (idx, b"".join(s.tobytes() for s in sides))
            got = qp_memo.get(key)
            if got is None:
                Ls, Us = [], []
                for h in range(H):
                    c = Bs[h]["cands"][idx[h]]
                    L, U = self._rows(h, Bs[h], c[6], sides[h], idx[h])
                    Ls.append(L)
                    Us.append(U)
                qc.L = np.concatenate(Ls + [eq0, Lb0])
                qc.U = np.concatenate(Us + [eq0, Ub0])
                if certs is not None and certs.proves(qc.L, qc.U):
                    # An earlier tuple's Farkas certificate proves this one infeasible too.
                    st_["n_cert_reused"] += 1
                    if self.audit is not None:
                        self.audit.append(("cert", qc._Adense, qc.L.copy(), qc.U.copy()))
                    got = qp_memo[key] = ("infeasible", None, np.inf)
                    return got
                st_["nodes"] += 1
                kind, z, _, lb = qc.solve(empty, empty)
                if kind == "infeasible" and certs is not None and qc.last_cert is not None:
                    certs.add(qc.last_cert)
                const = sum(p[h] * Bs[h]["consts"][idx[h]] for h in range(H))
                got = qp_memo[key] = (kind, z, lb + const if kind == "ok" else lb)
            return got

        def streams_for():
            """The leaf streams per class of the first S lane commands: (one list of H streams
            per class that every branch has, the streams that search).  A branch's classes
            share its QP memo; a tuple's leaves are all of one class (non-anticipativity of
            the lane commands), so no leaf of a class that some branch lacks is ever made."""
            classes = []
            for B in Bs[:1 if mirror else H]:
                cls: dict = {}
                for i, c in enumerate(B["cands"]):   # (one program: its leaves agree anyway)
                    cls.setdefault(() if mirror else tuple(int(v) for v in c[0][:S]),
                                   []).append(i)
                classes.append(cls)
            keys = [k for k in classes[0] if all(k in c_ for c_ in classes)]
            out, own = [], []
            for k in keys:
                if mirror:
                    base = _BranchStream(self, 0, Bs[0], 1.0, sq[0], deadline, classes[0][k],
                                         memos[0])
                    own.append(base)
                    out.append([_Scaled(base, p[h]) for h in range(H)])
                    continue
                row = [_BranchStream(self, h, B, p[h], sq[h], deadline, classes[h][k],
                                     memos[h]) for h, B in enumerate(Bs)]
                own += row
                out.append(row)
            return out, own

        memos = [dict() for _ in range(H)]

        # The coupling gap: a leaf's own QP over branch h's region R (point x_h, bound b_h)
        # gives p_h J_h(z) >= b_h + p_h/2 (z - x_h)' P_h (z - x_h) on R (the Lagrangian at the
        # multipliers of the rigorous dual bound is that quadratic: its gradient at x_h is the
        # residual the bound cancels), so with the shared inputs w = z[:S] alike in every branch,
        # sum_h p_h J_h >= sum_h b_h + min_w sum_h p_h/2 (w - x_h[:S])' M_h (w - x_h[:S]), M_h the
        # Schur complement of P_h on its first S commands.
        Ms = []
        for h, B in enumerate(Bs):
            key = B["qd"].P.data.tobytes()   # a function of the weights: repeats across steps
            M = self._schur.get(key)
            if M is None:
                Ph = B["qd"].P.toarray()
                M = Ph[:S, :S] - Ph[:S, S:] @ np.linalg.solve(Ph[S:, S:], Ph[S:, :S])
                if len(self._schur) >= 64:
                    self._schur.clear()
                self._schur[key] = M
            Ms.append(p[h] * M)
        Msum_inv = np.linalg.inv(sum(Ms)) if S else None

        def coupling_gap(zs):
            w = Msum_inv @ sum(M @ z_[:S] for M, z_ in zip(Ms, zs))
            return 0.5 * sum(float((z_[:S] - w) @ M @ (z_[:S] - w)) for M, z_ in zip(Ms, zs))

        def walk(classes, own):
            """The best-first walk over tuples of the streams' leaves (module docstring, 1-5),
            one walk per class of the first lane commands in one queue: (reason "done" or
            "time", heap, leaves, unresolved)."""
            tie = itertools.count()
            # (bound, tie, "gen", (class, pos), exact) | (bound, tie, "node", idx, sides, z)
            heap, seen, regions, leaves = [], set(), set(), []
            unresolved = np.inf
            for ci, row in enumerate(classes):
                lows = [s_.lower(0) for s_ in row]
                if all(lo is not None for lo in lows):
                    seen.add((ci, (0,) * H))
                    heapq.heappush(heap, (sum(lows), next(tie), "gen", (ci, (0,) * H), False))
            while heap:
                if (deadline is not None and time.perf_counter() > deadline) or any(
                        s_.timed_out for s_ in own):
                    return "time", heap, leaves, unresolved
                top = heap[0]
                if top[0] >= inc["cost"] - REL_GAP * max(1.0, abs(inc["cost"])):
                    break
                heapq.heappop(heap)
                if top[2] == "gen":
                    (ci, pos), exact = top[3], top[4]
                    streams = classes[ci]
                    if not exact:
                        # Refine the bound of the leaves not generated yet: one step of each
                        # such stream, then the tuple goes back under the sum of its leaves'
                        # bounds or their streams' open bounds (no future leaf is better),
                        # until every leaf exists.
                        for h in range(H):
                            if not streams[h].has(pos[h]):
                                streams[h].advance()
                        lows = [streams[h].lower(pos[h]) for h in range(H)]
                        if any(lo is None for lo in lows):
                            continue   # a stream ended before this leaf (or the time limit)
                        ready = all(streams[h].has(pos[h]) for h in range(H))
                        heapq.heappush(heap, (max(top[0], sum(lows)), next(tie), "gen",
                                              (ci, pos), ready))
                        continue
                    for h in range(H):   # successors in the walk, under a lazy bound: the
                        nxt = pos[:h] + (pos[h] + 1,) + pos[h + 1:]   # next leaf is no better
                        if (ci, nxt) not in seen:
                            seen.add((ci, nxt))
                            heapq.heappush(heap, (top[0], next(tie), "gen", (ci, nxt), False))
                    leaf = [streams[h].get(pos[h]) for h in range(H)]
                    idx = tuple(lf[1] for lf in leaf)
                    st_["n_tuples"] += 1
                    sides = tuple(lf[2] for lf in leaf)
                    key = (idx, b"".join(x_.tobytes() for x_ in sides))
                    if key in regions:
                        continue   # the same region reached through another tuple
                    regions.add(key)
                    zs = [lf[3] for lf in leaf]
                    if all(np.all(np.abs(z_[:S] - zs[0][:S]) <= 1e-9) for z_ in zs[1:]):
                        # The branches' own optima (under the prices, whose terms cancel
                        # where the inputs agree) already share the first inputs: their
                        # point is the coupled QP's optimum for this tuple, under its bound.
                        st_["n_skipped"] += 1
                        heapq.heappush(heap, (top[0], next(tie), "node", idx, sides,
                                              np.concatenate(zs)))
                        continue
                    b = top[0]
                    b = max(b, sum(lf[4] for lf in leaf) + coupling_gap(zs))
                    heapq.heappush(heap, (b, next(tie), "node", idx, sides, None))
                    continue
                _, _, _, idx, sides, z = top
                if z is None:
                    kind, z, lb = coupled(idx, sides)
                    if self.audit is not None:
                        self.audit.append(("bound", top[0], kind, lb))
                    if kind == "infeasible":
                        continue
                    if kind in ("unbounded", "error"):
                        st_["n_unverified"] += 1
                        unresolved = min(unresolved, top[0])
                        continue
                    heapq.heappush(heap, (max(top[0], lb), next(tie), "node", idx, sides, z))
                    continue
                # Which group of which branch does z leave on no single side?
                worst, pick = 0.0, None
                betas = []
                for h in range(H):
                    sub, B = self.subs[h], Bs[h]
                    c = B["cands"][idx[h]]
                    zh = z[h * nz:(h + 1) * nz]
                    if sub.K1:
                        g = (sub.C_coll @ zh - B["e_coll"]).reshape(sub.K1, 2, N)
                        self.entry_slack(B, idx[h], g, zh)
                        beta, w_h, p_h = group_sides(g, c[4], sides[h], tol_feas)
                        if p_h is not None and (pick is None or w_h > worst):
                            worst, pick = w_h, (h, *p_h)
                    else:
                        beta = np.zeros((0, N))
                    betas.append(beta)
                if pick is None:   # a leaf: assemble the composite point and check it
                    xs = []
                    for h in range(H):
                        ul, _, mu, rho = Bs[h]["cands"][idx[h]][:4]
                        xs.append(self.subs[h]._assemble(Bs[h]["st"], z[h * nz:(h + 1) * nz],
                                                         ul, mu, rho, betas[h]))
                    x = cm.compose(xs)
                    # The node QP's objective at z is the program's cost at x (the condensed
                    # QP is the program with the states eliminated; the lane costs are the
                    # sequences'): the cost reported (the tests compare it with gurobipy's).
                    cost = qc._obj(z) + sum(p[h] * Bs[h]["consts"][idx[h]] for h in range(H))
                    if cost < inc["cost"] and feasible(x):
                        leaves.append(top[0])
                        inc["cost"], inc["x"] = cost, x
                    elif cost < inc["cost"]:
                        st_["n_unverified"] += 1
                        unresolved = min(unresolved, top[0])
                    else:
                        leaves.append(top[0])
                    continue
                st_["n_branch"] += 1
                h, q, k0, k1 = pick
                c = Bs[h]["cands"][idx[h]]
                for val in (1, 0):
                    child = sides[h].copy()
                    child[q, k0:k1] = val
                    child = self.subs[h]._propagate(child, c[4], c[5], Bs[h]["view"]["order"])
                    if child is not None:
                        ch = sides[:h] + (child,) + sides[h + 1:]
                        heapq.heappush(heap, (top[0], next(tie), "node", idx, ch, None))
            return "done", heap, leaves, unresolved

        streams, own = streams_for()
        reason, heap, leaves, unresolved = walk(streams, own)
        timed_out = reason == "time"
        unresolved = min([unresolved] + [s_.unresolved for s_ in own])
        n_unverified = st_["n_unverified"] + sum(s_.n_unverified for s_ in own)
        nodes = st_["nodes"] + sum(s_.nodes for s_ in own)
        inc_cost, inc_x = inc["cost"], inc["x"]
        bound = min([unresolved, inc_cost] + [e[0] for e in heap] + leaves)
        if any(s_.timed_out for s_ in own):
            timed_out, bound = True, -np.inf   # a stream's unexplored leaves are not bounded
        n_leaves = [sum(len(s_.leaves) for s_ in own if s_.h == h) for h in range(len(Bs))]
        if mirror:
            n_leaves = n_leaves[:1]
        detail = (f"contingency bnb: {H} branches, {[len(B['cands']) for B in Bs]} lane "
                  f"sequences, {n_leaves} branch leaves"
                  + (" (no target NV: one search)" if mirror else "") + ", "
                  f"{st_['n_tuples']} tuples ({st_['n_skipped']} without a coupled QP, "
                  f"{st_['n_cert_reused']} proven infeasible by an earlier certificate), "
                  f"{nodes} QPs, {st_['n_branch']} side branchings"
                  + (f", {n_unverified} node QPs failed/unverified" if n_unverified else ""))
        return search_outcome(inc_x, inc_cost, nodes, bound, detail, timed_out, n_unverified)


class _BranchStream:
    """Branch h's leaves in nondecreasing bound, generated on demand by its own best-first
    search (merge_bnb's, the first input free, weighted by p_h): ``get(j)`` is the j-th leaf
    (p_h times its bound incl. the lane cost, candidate index, fixed sides), None when the
    branch has no more.  A node QP that fails makes ``unresolved`` -inf (no bound is claimed
    for what it held)."""

    def __init__(self, solver, h, B, p_h, qp, deadline=None, subset=None, memo=None):
        self.solver, self.h, self.B, self.p, self.qp = solver, h, B, float(p_h), qp
        self.leaves, self.heap, self.tie = [], [], itertools.count()
        self.nodes = self.n_unverified = 0
        self.unresolved = np.inf
        self.memo = {} if memo is None else memo   # shared by a branch's streams
        self.deadline, self.timed_out = deadline, False
        self.m_b = B["m_b"]
        cands = B["cands"]
        subset = range(len(cands)) if subset is None else subset
        if len(subset):   # root: the collision-free QP of the smallest r bounds every sequence
            # (of the branch: one QP, in the memo the branch's streams share)
            r0 = min(c[6] for c in cands)
            kind, _, lb0 = self._qp(r0, np.full((solver.subs[h].K1, solver.N), -1, dtype=int),
                                    None)
            if kind != "infeasible":
                for i in subset:
                    c = cands[i]
                    heapq.heappush(self.heap, (self.p * (lb0 + B["consts"][i]), next(self.tie),
                                               i, c[7], None, None))

    def _qp(self, r, side, i):
        on = (np.zeros(side.shape, bool) if i is None
              else self.solver.entry_on(self.B, i, side))
        key = (r, side.tobytes(), on.tobytes())
        if key not in self.memo:
            self.nodes += 1
            L, U = self.solver._rows(self.h, self.B, r, side, i)
            q = self.qp
            q.L = np.concatenate([L, q.L[self.m_b:]])
            q.U = np.concatenate([U, q.U[self.m_b:]])
            kind, z, _, lb = q.solve(np.zeros(0), np.zeros(0))
            if kind in ("unbounded", "error"):
                self.n_unverified += 1
                self.unresolved = -np.inf
                kind = "infeasible"   # dropped here; the bound is not claimed (unresolved)
            self.memo[key] = (kind, z, lb)
        return self.memo[key]

    def get(self, j):
        while len(self.leaves) <= j and self.heap:
            if self.deadline is not None and time.perf_counter() > self.deadline:
                self.timed_out = True   # no leaf: the caller stops at the time limit
                return None
            self._step()
        return self.leaves[j] if j < len(self.leaves) else None

    def has(self, j) -> bool:
        return j < len(self.leaves)

    def advance(self):
        """One step of the search (one node popped), unless it has ended or timed out."""
        if self.heap and not self.timed_out:
            if self.deadline is not None and time.perf_counter() > self.deadline:
                self.timed_out = True
                return
            self._step()

    def lower(self, j):
        """A lower bound of leaf j's bound: its own if generated, else the least bound of the
        open nodes (every later leaf lies below one of them); None if there is no leaf j."""
        if j < len(self.leaves):
            return self.leaves[j][0]
        if not self.heap or self.timed_out:
            return None
        return self.heap[0][0]

    def _step(self):
        solver, B, N = self.solver, self.B, self.solver.N
        sub = solver.subs[self.h]
        lb_i, _, i, side, z, own = heapq.heappop(self.heap)
        c = B["cands"][i]
        if z is None:
            kind, z, lb = self._qp(c[6], side, i)
            if kind == "infeasible":
                return
            own = self.p * (lb + B["consts"][i])
            heapq.heappush(self.heap, (max(lb_i, own), next(self.tie), i, side, z, own))
            return
        worst, pick = 0.0, None
        if sub.K1:
            g = (sub.C_coll @ z - B["e_coll"]).reshape(sub.K1, 2, N)
            solver.entry_slack(B, i, g, z)
        tol = 0.5 * FEAS_TOL
        for q in range(sub.K1):
            for k0, k1 in c[4][q]:
                if side[q, k0] >= 0:
                    continue
                va = max(0.0, -float(g[q, 0, k0:k1].min()))
                vb = max(0.0, -float(g[q, 1, k0:k1].min()))
                if va > tol and vb > tol and (pick is None or min(va, vb) > worst):
                    worst, pick = min(va, vb), (q, k0, k1)
        if pick is None:
            self.leaves.append((lb_i, i, side, z, own))
            return
        q, k0, k1 = pick
        for val in (1, 0):
            child = side.copy()
            child[q, k0:k1] = val
            child = sub._propagate(child, c[4], c[5], B["view"]["order"])
            if child is not None:
                heapq.heappush(self.heap, (lb_i, next(self.tie), i, child, None, None))


class _CertPool:
    """Verified Farkas certificates of coupled QPs proven infeasible in one search (the coupled
    engine's ``last_cert``), tested on the next tuples' row bounds before their QP is solved.

    A certificate y of the rows L <= [A; I_b] x <= U proves infeasibility wherever the rigorous
    test of ``dual_bound(cert=True)`` holds for the new bounds; tuples that share the
    branches' regions on which an infeasibility rests (often two branches' lane sequences
    and sides, whatever the third) are proven by it at the cost of a few vector products.  The
    screen below is that test restricted to the certificate's support among the general rows
    (the bound rows' multipliers are recomputed, as the test does); a positive screen is
    confirmed by the engine's own test (``proves_infeasible``) before it is accepted."""

    MAX = 64   # certificates kept, most recently useful first

    def __init__(self, qp):
        self.qp = qp
        self.pool: list = []
        self.m = qp.data.m
        self.rows_b = qp.row_of[qp.bounded]
        self.free = np.setdiff1d(np.arange(qp.n), qp.bounded)

    def add(self, cert):
        y = np.asarray(cert, float)
        g = np.flatnonzero(y[:self.m])
        Ag = self.qp._Adense[g]
        self.pool.insert(0, (y, g, y[g], Ag, Ag.T @ y[g]))
        del self.pool[self.MAX:]

    def proves(self, L, U) -> bool:
        rows_b = self.rows_b
        Lb, Ub = L[rows_b], U[rows_b]
        Lb_inf, Ub_inf = ~np.isfinite(Lb), ~np.isfinite(Ub)
        for n, (y, g, yg, Ag, psi0) in enumerate(self.pool):
            Lg, Ug = L[g], U[g]
            drop = (~np.isfinite(Ug) & (yg > 0)) | (~np.isfinite(Lg) & (yg < 0))
            if drop.any():
                yg = np.where(drop, 0.0, yg)
                psi = Ag.T @ yg
            else:
                psi = psi0
            yb = -psi[self.qp.bounded]
            yb = np.where(Ub_inf, np.minimum(yb, 0.0), yb)
            yb = np.where(Lb_inf, np.maximum(yb, 0.0), yb)
            with np.errstate(invalid="ignore"):
                h = (float(np.where(yg > 0, yg * Ug, 0.0).sum()
                           + np.where(yg < 0, yg * Lg, 0.0).sum())
                     + float(np.where(yb > 0, yb * Ub, 0.0).sum()
                             + np.where(yb < 0, yb * Lb, 0.0).sum()))
            res = float(np.abs(psi[self.qp.bounded] + yb).sum() + np.abs(psi[self.free]).sum())
            if -h - 10.0 * res > 0 and self.qp.proves_infeasible(y, L, U):
                if n:
                    self.pool.insert(0, self.pool.pop(n))
                return True
        return False


class _Scaled:
    """A branch stream's leaves with their bounds scaled by p_h (identical branches)."""

    def __init__(self, base: _BranchStream, factor: float):
        self.base, self.factor = base, float(factor)

    def get(self, j):
        lf = self.base.get(j)
        return None if lf is None else (self.factor * lf[0],) + tuple(lf[1:])

    def has(self, j) -> bool:
        return self.base.has(j)

    def advance(self):
        self.base.advance()

    def lower(self, j):
        lo = self.base.lower(j)
        return None if lo is None else self.factor * lo


class BoundContingencyBnb:
    """A StructuredContingencyBnb with the update it solves (the seam's ``structured``)."""

    def __init__(self, solver: StructuredContingencyBnb, update):
        self.solver, self.update = solver, update
        self.prog = solver.cm.prog

    def __call__(self, data_full, time_limit_s=None, x0=None):
        return self.solver.solve_update(self.update, data_full, time_limit_s, x0)
