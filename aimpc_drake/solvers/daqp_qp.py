"""A dense dual active-set QP engine (DAQP) with the interface of the OSQP node wrapper.

Used under the structured branch-and-bound (:mod:`aimpc_drake.solvers.merge_bnb`), whose node QPs are
small and dense (2N variables).  An active-set method returns the exact optimum of such a QP (to
round-off) in a few dozen pivots, where OSQP's ADMM needs hundreds of iterations and a polish.
Lower bounds stay rigorous: they are computed from DAQP's multipliers by the same dual-bound
formula as the OSQP path (:meth:`aimpc_drake.solvers.bnb.OsqpQP.dual_bound`), which is valid for any
multiplier vector.  OSQP remains available (``qp_engine="osqp"``) and is used when DAQP is not
installed.

One engine serves all nodes of a search: H and the rows are the same, only the row bounds
change, so DAQP's workspace (``daqp.Model``: H factorised, the rows transformed) is set up at the
first node and given the new bounds at each later one, every node from the same cold working
set.  A DAQP "infeasible" is accepted only with a proof, tried cheapest first: a one-row range
test over the variables' box (it decides most infeasible nodes of the merge search), DAQP's own
multipliers as a Farkas certificate, the multipliers of the same QP with soft rows (a second
workspace), and last HiGHS's simplex on the feasibility LP; each certificate is checked by the
rigorous test of ``dual_bound(cert=True)``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from .osqp_qp import OsqpQP

try:  # HiGHS as scipy ships it: a persistent model whose row bounds change per check
    from scipy.optimize._highspy import _core as _highs

    HAVE_HIGHS_CORE = hasattr(_highs, "_Highs") and hasattr(_highs, "HighsLp")
except ImportError:  # pragma: no cover - other scipy builds: linprog per check
    _highs = None
    HAVE_HIGHS_CORE = False

try:  # optional dependency
    import daqp

    HAVE_DAQP = True
except ImportError:  # pragma: no cover - exercised only without daqp
    daqp = None
    HAVE_DAQP = False

_EXIT_OPTIMAL = (1, 2)       # optimal, soft optimal
_EXIT_INFEASIBLE = (-1,)
_EXIT_UNBOUNDED = (-3,)
_BIG = 1e30
PD_MEMO_MAX = 64  # Hessians whose definiteness verdict is kept per solver cache
ROW_PROOF_MARGIN = 1e-6  # relative margin of the one-row infeasibility proof (_row_infeasible)
SOFT_RHO = 1e-6  # DAQP's soft-row weight 1/rho of the certificate QP (_soft_certificate)
# A solved node's point is the optimum of a later node whose rows it relaxes (every bound of the
# later node as tight or tighter) when it satisfies the later node's rows to this tolerance
# (absolute, on the rows' values): a thousandth of DAQP's own primal tolerance (1e-6), so the
# point is one DAQP would return for that node too (_relaxed_optimum).
RELAXATION_FEAS_TOL = 1e-9
RELAXATIONS_KEPT = 16  # solved nodes per engine that later nodes are tested against


class _NoSettings:
    """Stands in for OSQP's settings object (the active-set result is already exact)."""

    def update_settings(self, **_):
        pass


def row_split(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(max(A, 0), min(A, 0), |A|): what :func:`row_range_misses` reads of the rows."""
    return np.maximum(A, 0.0), np.minimum(A, 0.0), np.abs(A)


def row_range_misses(split, L, U, xl, xu) -> np.ndarray:
    """Per row of ``L <= A x <= U`` (``split = row_split(A)``): whether its range over the
    finite box ``xl <= x <= xu`` misses [L_i, U_i] by more than ``ROW_PROOF_MARGIN`` (1 + |bound|
    + sum_j |a_ij| (1 + max(|xl_j|, |xu_j|))), a margin far above round-off.  Any such row
    proves the rows infeasible on the box (the Farkas certificate e_i with the box's
    multipliers -a_i)."""
    Ap, An, Aa = split
    hi = Ap @ xu + An @ xl
    lo = Ap @ xl + An @ xu
    scale = 1.0 + Aa @ (1.0 + np.maximum(np.abs(xl), np.abs(xu)))
    with np.errstate(invalid="ignore"):
        return ((np.isfinite(L) & (hi < L - ROW_PROOF_MARGIN * (scale + np.abs(L))))
                | (np.isfinite(U) & (lo > U + ROW_PROOF_MARGIN * (scale + np.abs(U)))))


class DaqpQP(OsqpQP):
    """``L <= [A; I_b] x <= U`` solved densely by DAQP; same attributes as `OsqpQP`."""

    # With ``keep_cert``, a node proven infeasible leaves its verified Farkas certificate
    # (multipliers of the stacked rows, max |y| = 1) in ``last_cert`` (None otherwise), for a
    # caller that tests it on other nodes (``proves_infeasible``).
    keep_cert = False
    last_cert = None
    _found = None

    def __init__(self, data, cache=None):  # noqa: D107 - see class docstring
        # The stacked rows depend only on A and on which variables have finite bounds: reuse
        # them while the caller passes the same A object (the structured search's A is fixed).
        fin = ((np.isfinite(data.xl) | np.isfinite(data.xu)).tobytes()
               + np.asarray(data.binary, np.int64).tobytes())
        ent = cache.get("daqp_stack") if cache is not None else None
        if ent is not None and ent[0] is data.A and ent[1] == fin:
            (self.n, self.bounded, self.row_of, self.A, self.AT, self.brows,
             self._Adense) = ent[2]
            self.data = data
            self.L = np.concatenate([data.l, data.xl[self.bounded]])
            self.U = np.concatenate([data.u, data.xu[self.bounded]])
            self.P = data.P
        else:
            self._stack(data)
            self._Adense = np.ascontiguousarray(self.A.toarray())
            if cache is not None:
                cache["daqp_stack"] = (data.A, fin, (self.n, self.bounded, self.row_of, self.A,
                                                     self.AT, self.brows, self._Adense))
        self._f = np.ascontiguousarray(data.q, dtype=float)
        # DAQP factorises H: a singular H (e.g. costs linear in some variables) needs its
        # proximal-point outer loop, which returns the exact optimum of the unregularised QP.
        # (The verdict is a function of H: kept per H, which repeats across updates whenever
        # the NV weights do.)  A caller that passes the same P object again (the structured
        # search while the NV weights stay) gets the dense H and the verdict it had.
        last = cache.get("daqp_H") if cache is not None else None
        if last is not None and last[0] is self.P:
            self._H, pd = last[1], last[2]
        else:
            self._H = np.ascontiguousarray(self.P.toarray())
            pd = None
        memo = cache.setdefault("daqp_pd", {}) if cache is not None else {}
        if pd is None:
            pd = memo.get((self._H.shape, self._H.tobytes()))
        if pd is None:
            try:
                np.linalg.cholesky(self._H + 1e-12 * np.eye(self.n) if self.n else self._H)
                pd = self.n == 0 or bool(np.linalg.eigvalsh(self._H).min()
                                         > 1e-9 * max(1.0, float(np.abs(self._H).max())))
            except np.linalg.LinAlgError:
                pd = False
            if len(memo) >= PD_MEMO_MAX:
                memo.clear()
            memo[(self._H.shape, self._H.tobytes())] = pd
        if cache is not None:
            cache["daqp_H"] = (self.P, self._H, pd)
        self._opts = {} if pd else {"eps_prox": -1.0}  # DAQP picks the regularisation
        self.m_ = _NoSettings()
        self._osqp = None  # OSQP on the same rows, for nodes DAQP does not solve
        self.n_fallback = 0
        self.reused = False
        self.n_cert_ok = 0
        self.n_cert_unverified = 0
        self._cache = cache
        self._lp = None
        self._model = None   # the DAQP workspace of this QP (``_daqp``)
        self._model_entry = None   # the workspace's entry: model, the arrays it reads, its owner
        self._soft = None    # and of its soft-row form (``_soft_certificate``)
        self._soft_arrays = None
        self._solved = []    # (L, U, A x, x, y, lb) of this engine's optimal nodes
        self.n_relaxed = 0   # nodes answered by a relaxation's optimum (_relaxed_optimum)

    def set_time_limit(self, seconds):
        pass

    def _daqp(self, bu, bl, sense):
        """DAQP on this QP with row bounds ``bl <= [A; I_b] x <= bu``: one workspace, set up
        (H factorised, the constraint rows transformed) at the first node and given only the
        new bounds afterwards; every node starts from the same cold working set (``sense``
        passed each time), so a node's result does not depend on the order in which the
        search visits the nodes.  With a solver cache the workspace outlives the engine: the
        next engine with the same rows and an equal H (a later update with the same NV
        weights) gives it only its cost vector, which DAQP turns into the same transformed
        problem a new setup computes."""
        if self._model is None:
            ent = self._cache.get("daqp_model") if self._cache is not None else None
            if (ent is not None and ent["A"] is self._Adense and ent["opts"] == self._opts
                    and (ent["H"] is self._H or np.array_equal(ent["H"], self._H))):
                # The same H and rows as the last update's engine (the NV weights and the
                # rows unchanged): its workspace takes the new cost vector, H's factorisation
                # and the transformed rows are kept (the same arithmetic as a new setup).
                model = ent["model"]
                ok = model.update(f=self._f, bupper=bu, blower=bl, sense=sense) >= 0
                ent["f"], ent["owner"] = self._f, self
            else:
                model = daqp.Model()
                if self._opts:
                    model.settings = self._opts
                ok = model.setup(self._H, self._f, self._Adense, bu, bl, sense)[0] >= 0
                # The workspace with the arrays it reads (kept as long as it is).
                ent = {"model": model, "A": self._Adense, "H": self._H, "f": self._f,
                       "opts": dict(self._opts), "owner": self}
                if ok and self._cache is not None:
                    self._cache["daqp_model"] = ent
            if not ok and self._cache is not None:
                self._cache.pop("daqp_model", None)
            self._model = model if ok else False
            self._model_entry = ent
        elif self._model is not False and self._model_entry["owner"] is not self:
            # A later engine took the shared workspace: it gets this engine's cost vector back.
            ent = self._model_entry
            ok = self._model.update(f=self._f, bupper=bu, blower=bl, sense=sense) >= 0
            ent["f"], ent["owner"] = self._f, self
        elif self._model is not False:
            ok = self._model.update(bupper=bu, blower=bl, sense=sense) >= 0
        else:
            ok = False
        if not ok:   # a setup DAQP refuses (e.g. dependent equalities): its one-shot solve
            self._model = False
            return daqp.solve(self._H, self._f, self._Adense, bu, bl, sense, **self._opts)
        if self._model_entry is not None:   # the workspace may read them until replaced
            self._model_entry["bounds"] = (bu, bl, sense)
        return self._model.solve()

    # Dense products for the dual bound (scipy.sparse's per-call overhead dominated here).
    def _ATy(self, y):
        return self._Adense.T @ y

    def _Px(self, x):
        return self._H @ x

    def _Ax(self, x):
        return self._Adense @ x

    def _obj(self, x, Px=None):
        return float(0.5 * x @ (self._H @ x if Px is None else Px) + self._f @ x + self.data.c)

    def _row_infeasible(self, L, U) -> bool:
        """A one-row proof of infeasibility (:func:`row_range_misses`) over the variables' box
        (their bound rows); its margin is far above the LP's tolerances too, so that this never
        contradicts the LP check's verdict."""
        ent = self._cache.get("daqp_rows") if self._cache is not None else None
        if ent is None or ent[0] is not self._Adense:
            A = self._Adense
            ent = (self._Adense,) + row_split(A)
            if self._cache is not None:
                self._cache["daqp_rows"] = ent
        _, Ap, An, Aa = ent
        rows = self.row_of[self.bounded]
        xl = np.full(self.n, -np.inf)
        xu = np.full(self.n, np.inf)
        xl[self.bounded], xu[self.bounded] = L[rows], U[rows]
        if not (np.all(np.isfinite(xl)) and np.all(np.isfinite(xu))):
            return False   # an unbounded variable: no finite row range (the LP decides)
        miss = row_range_misses((Ap, An, Aa), L, U, xl, xu)
        if self.keep_cert and miss.any():
            e = np.zeros(L.size)
            e[int(np.flatnonzero(miss)[0])] = 1.0
            self._found = self._verified(e, L, U)
        return bool(miss.any())

    def _multiplier_certificate(self, info, L, U) -> bool:
        """A DAQP solve's multipliers (``info``: at its infeasible exit, or of the soft-row QP)
        as a Farkas certificate, if they pass the rigorous test (DAQP's sign convention is the
        opposite of ours: both signs are tried); the verified one is kept in ``_found``."""
        lam = np.asarray(info["lam"], dtype=float)
        if lam.size != L.size or not np.isfinite(lam).all():
            return False
        for cert in (-lam, lam):
            if self.dual_bound(None, cert, L, U, cert=True) > 0:
                self._found = cert / float(np.max(np.abs(cert)))
                return True
        return False

    def _verified(self, y, L, U):
        """``y`` or ``-y`` scaled to max |y| = 1 if it passes the rigorous certificate test,
        else None."""
        for cert in (-y, y):
            if self.dual_bound(None, cert, L, U, cert=True) > 0:
                return cert / float(np.max(np.abs(cert)))
        return None

    def proves_infeasible(self, cert, L, U) -> bool:
        """Whether the Farkas certificate ``cert`` (a ``last_cert``) proves the rows with bounds
        L, U infeasible: the rigorous test of ``dual_bound(cert=True)``."""
        return self.dual_bound(None, cert, L, U, cert=True) > 0

    def _soft_certificate(self, L, U, sense) -> bool:
        """A Farkas certificate from DAQP itself: the same QP with its general inequality rows
        soft (DAQP's slacks, penalised with weight 1 / ``SOFT_RHO``; the variable bounds and the
        equalities stay hard) is always solvable, and where the rows cannot all hold its
        multipliers, scaled, are a Farkas ray of the hard rows up to a residual of order
        ``SOFT_RHO`` times the cost gradient.  True only when that vector passes the rigorous
        certificate test (:meth:`OsqpQP.dual_bound` with ``cert=True``: the residual cancelled
        by the bound rows, h(y) < 0 left); otherwise the caller asks HiGHS.  Only when every
        variable has both bounds: then the bound rows cancel the residual exactly."""
        box = self.row_of[self.bounded]
        if self.bounded.size != self.n or not np.all(np.isfinite(L[box]) & np.isfinite(U[box])):
            return False
        soft = sense.copy()
        soft[:self.data.m] |= np.where(soft[:self.data.m] == 0, 8, 0).astype(np.int32)
        bu, bl = np.clip(U, -_BIG, _BIG), np.clip(L, -_BIG, _BIG)
        try:
            if self._soft is None:
                model = daqp.Model()
                model.settings = {**self._opts, "rho_soft": SOFT_RHO}
                if model.setup(self._H, self._f, self._Adense, bu, bl, soft)[0] < 0:
                    self._soft = False
                    return False
                self._soft = model
            elif self._soft is False:
                return False
            elif self._soft.update(bupper=bu, blower=bl, sense=soft) < 0:
                return False
            self._soft_arrays = (bu, bl, soft)
            _, _, exitflag, info = self._soft.solve()
        except (RuntimeError, ValueError):   # pragma: no cover - a DAQP build without it
            self._soft = False
            return False
        return exitflag in _EXIT_OPTIMAL and self._multiplier_certificate(info, L, U)

    def _lp_infeasible(self, L, U) -> bool:
        """Independent check of an infeasibility verdict: HiGHS's simplex on the feasibility LP
        L <= A x <= U (True only if HiGHS also proves it infeasible)."""
        if HAVE_HIGHS_CORE:
            verdict = self._highs_lp().infeasible(L, U)
            if verdict and self.keep_cert:   # HiGHS's dual ray, if it passes the test
                ray = self._highs_lp().ray()
                if ray is not None and ray.size == L.size and np.all(np.isfinite(ray)):
                    self._found = self._verified(ray, L, U)
            if verdict is not None:
                return verdict
        A = self._Adense
        up, lo = np.isfinite(U), np.isfinite(L)
        eq = up & lo & (L == U)
        up &= ~eq
        lo &= ~eq
        A_ub = np.vstack([A[up], -A[lo]])
        b_ub = np.concatenate([U[up], -L[lo]])
        res = linprog(np.zeros(self.n), A_ub=A_ub if A_ub.size else None,
                      b_ub=b_ub if b_ub.size else None,
                      A_eq=A[eq] if eq.any() else None, b_eq=U[eq] if eq.any() else None,
                      bounds=[(None, None)] * self.n, method="highs")
        return res.status == 2  # 2: infeasible

    def _highs_lp(self) -> "_FeasibilityLp":
        """The feasibility LP over this node QP's rows, kept with the stacked rows (the same
        A for every node of the search and every update of the same program)."""
        if self._lp is None:
            ent = self._cache.get("daqp_lp") if self._cache is not None else None
            if ent is not None and ent[0] is self._Adense:
                self._lp = ent[1]
            else:
                self._lp = _FeasibilityLp(self._Adense)
                if self._cache is not None:
                    self._cache["daqp_lp"] = (self._Adense, self._lp)
        return self._lp

    def _fallback(self, L, U, x0, y0):
        if self._osqp is None:
            self._osqp = OsqpQP(self.data, None)
        self.n_fallback += 1
        o = self._osqp
        o.L, o.U = L, U
        return o.solve(L[o.brows], U[o.brows], x0, y0)

    def _relaxed_optimum(self, L, U):
        """The optimum of an earlier node of this engine whose rows relax these (L' <= L,
        U' >= U) and whose point satisfies these rows (to ``RELAXATION_FEAS_TOL``), else None.
        Such a point is this node's optimum: the same cost over a subset of the relaxation's
        feasible set that contains the relaxation's minimiser; the relaxation's lower bound
        (from its multipliers, valid for any multiplier vector) bounds this node too.  In a
        structured search a node with more fixed sides or a later ramp row is often decided
        this way by its parent's point (no DAQP solve)."""
        tol = RELAXATION_FEAS_TOL
        for Lp, Up, Ax, x, y, lb in self._solved:
            if ((Ax >= L - tol).all() and (Ax <= U + tol).all()
                    and (Lp <= L).all() and (Up >= U).all()):
                return "ok", x.copy(), y.copy(), lb
        return None

    def solve(self, bl, bu, x0=None, y0=None, retry=True):
        L, U = self._bounds(bl, bu)
        if L.size != self._Adense.shape[0] or U.size != L.size:  # DAQP would read past them
            raise ValueError(f"DaqpQP: {L.size} row bounds for {self._Adense.shape[0]} rows")
        found = self._relaxed_optimum(L, U)
        if found is not None:
            self.last_cert = self._found = None
            self.n_relaxed += 1
            return found
        # Rows with equal bounds are equalities (sense 5: DAQP keeps them active throughout).
        sense = np.where(np.isfinite(L) & (L == U), 5, 0).astype(np.int32)
        x, fval, exitflag, info = self._daqp(np.minimum(np.maximum(U, -_BIG), _BIG),
                                             np.minimum(np.maximum(L, -_BIG), _BIG), sense)
        self.last_cert = self._found = None
        if exitflag in _EXIT_INFEASIBLE:
            # Accept DAQP's verdict only with a verified Farkas certificate: with huge
            # coefficients (big-M 1e6) it can misjudge a feasible node.  The proofs in the
            # order of what they cost and how often they decide the merge search's nodes: the
            # one-row range test, DAQP's multipliers at termination, the soft-row QP, HiGHS.
            if (self._row_infeasible(L, U) or self._multiplier_certificate(info, L, U)
                    or self._soft_certificate(L, U, sense) or self._lp_infeasible(L, U)):
                self.n_cert_ok += 1
                self.last_cert = self._found if self.keep_cert else None
                return "infeasible", None, None, float("inf")
            return self._fallback(L, U, x0, y0)
        if exitflag in _EXIT_UNBOUNDED:
            return "unbounded", None, None, -float("inf")
        if exitflag not in _EXIT_OPTIMAL:
            # Cycling, iteration limit, an overdetermined set of equalities (dependent or
            # contradictory rows), ...: this node goes to OSQP, whose infeasibility certificates
            # are verified (see OsqpQP.solve).
            return self._fallback(L, U, x0, y0)
        x = np.asarray(x, dtype=float).copy()
        y = np.asarray(info["lam"], dtype=float).copy()
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            return "error", None, None, -float("inf")
        Ax = self._Adense @ x
        lb = self.dual_bound(x, y, L, U, Ax=Ax)
        if len(self._solved) < RELAXATIONS_KEPT:
            self._solved.append((L, U, Ax, x.copy(), y.copy(), lb))
        return "ok", x, y, lb


class _FeasibilityLp:
    """HiGHS's LP "find x with L <= A x <= U" (zero cost, free x) for a fixed A: a check passes
    only the row bounds that changed since the last one, and the simplex starts from the last
    basis.  ``infeasible``: True when HiGHS proves the rows infeasible, False when it finds a
    point, None for any other outcome (the caller then runs the cold ``linprog`` check)."""

    def __init__(self, A: np.ndarray) -> None:
        m, n = A.shape
        Ac = sp.csc_matrix(A)
        lp = _highs.HighsLp()
        lp.num_col_, lp.num_row_ = n, m
        lp.col_cost_ = np.zeros(n)
        lp.col_lower_ = np.full(n, -np.inf)
        lp.col_upper_ = np.full(n, np.inf)
        self.L = np.full(m, -np.inf)
        self.U = np.full(m, np.inf)
        lp.row_lower_, lp.row_upper_ = self.L, self.U
        lp.a_matrix_.format_ = _highs.MatrixFormat.kColwise
        lp.a_matrix_.start_, lp.a_matrix_.index_ = Ac.indptr, Ac.indices
        lp.a_matrix_.value_ = Ac.data
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n, m
        self.h = _highs._Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.passModel(lp)

    def infeasible(self, L: np.ndarray, U: np.ndarray) -> bool:
        for i in np.flatnonzero((L != self.L) | (U != self.U)):
            self.h.changeRowBounds(int(i), float(L[i]), float(U[i]))
        self.L, self.U = L.copy(), U.copy()
        self.h.run()
        st = self.h.getModelStatus()
        if st == _highs.HighsModelStatus.kInfeasible:
            return True
        if st == _highs.HighsModelStatus.kOptimal:
            return False
        return None   # anything else: no verdict from the warm start

    def ray(self):
        """HiGHS's dual ray of the last check (row multipliers), None if it has none."""
        try:
            _, has, values = self.h.getDualRay()
        except (RuntimeError, TypeError, ValueError):   # pragma: no cover - other builds
            return None
        return np.asarray(values, dtype=float) if has else None
