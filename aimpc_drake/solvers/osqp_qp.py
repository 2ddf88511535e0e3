"""OSQP node-QP engine of the branch-and-bound trees: the stacked form ``L <= [A; I_b] x <= U``
and the rigorous dual bound from any multiplier vector (see :mod:`aimpc_drake.solvers.bnb`,
"Exactness").  Shared by the DAQP engine (:mod:`aimpc_drake.solvers.daqp_qp`), which uses its
stacking and its dual bound."""

from __future__ import annotations

import contextlib

import numpy as np
import osqp
import scipy.sparse as sp

from .extract import MiqpData

FEAS_TOL = 1e-6
_BIG = 1e30

OSQP_SETTINGS = dict(verbose=False, eps_abs=1e-6, eps_rel=1e-6, eps_prim_inf=1e-6,
                     eps_dual_inf=1e-6, polishing=True, polish_refine_iter=5,
                     max_iter=10000, warm_starting=True, adaptive_rho=True,
                     scaling=10, check_termination=10)

_S = osqp.SolverStatus
_SOLVED = (_S.OSQP_SOLVED.value,)
_APPROX = (_S.OSQP_SOLVED_INACCURATE.value, _S.OSQP_MAX_ITER_REACHED.value,
           _S.OSQP_TIME_LIMIT_REACHED.value)
_PINF = (_S.OSQP_PRIMAL_INFEASIBLE.value,)
_PINF_INACC = (_S.OSQP_PRIMAL_INFEASIBLE_INACCURATE.value,)
_DINF = (_S.OSQP_DUAL_INFEASIBLE.value, _S.OSQP_DUAL_INFEASIBLE_INACCURATE.value)



class _Sink:
    def write(self, text):
        return len(text)

    def flush(self):
        pass


_SINK = _Sink()


def _quiet_solve(model):
    """OSQP 1.1 prints "Polishing not needed" through Python's stdout even with
    verbose=False; keep stdout clean (``aimpc ... --json`` must print one object)."""
    with contextlib.redirect_stdout(_SINK):
        return model.solve(raise_error=False)


class OsqpQP:
    """OSQP wrapper for the stacked form ``L <= [A; I_b] x <= U``."""

    def _stack(self, data: MiqpData) -> None:
        """The stacked rows [A; I_b] (general rows, then one row per bounded variable) and their
        bounds; shared by every node-QP engine, and what `dual_bound` works on."""
        n, m = data.n, data.m
        self.data = data
        self.n = n
        fin = np.isfinite(data.xl) | np.isfinite(data.xu)
        fin[data.binary] = True
        self.bounded = np.flatnonzero(fin)
        nb = self.bounded.size
        self.row_of = np.full(n, -1, dtype=np.int64)
        self.row_of[self.bounded] = m + np.arange(nb)
        I = sp.csc_matrix((np.ones(nb), (np.arange(nb), self.bounded)), shape=(nb, n))
        self.A = sp.vstack([data.A, I], format="csc")
        self.A.sort_indices()
        self.AT = self.A.T.tocsr()
        self.L = np.concatenate([data.l, data.xl[self.bounded]])
        self.U = np.concatenate([data.u, data.xu[self.bounded]])
        self.P = data.P.tocsc()
        self.brows = self.row_of[data.binary]

    def __init__(self, data: MiqpData, cache: dict | None):
        self._stack(data)
        n = self.n
        self.Linf = ~np.isfinite(self.L)
        self.Uinf = ~np.isfinite(self.U)
        self.Lf = np.where(self.Linf, 0.0, self.L)
        self.Uf = np.where(self.Uinf, 0.0, self.U)
        Pt = sp.triu(self.P, format="csc")
        Pt.sort_indices()
        self.reused = False
        key = ("bnb", n, self.A.shape[0])
        ent = cache.get(key) if cache is not None else None
        osqp_l = np.clip(self.L, -_BIG, _BIG)
        osqp_u = np.clip(self.U, -_BIG, _BIG)
        if (ent is not None and np.array_equal(ent[0], Pt.indptr)
                and np.array_equal(ent[1], Pt.indices)
                and np.array_equal(ent[2], self.A.indptr)
                and np.array_equal(ent[3], self.A.indices)):
            self.m_ = ent[4]
            self.m_.update(q=data.q, l=osqp_l, u=osqp_u, Px=Pt.data, Ax=self.A.data)
            self.reused = True
        else:
            self.m_ = osqp.OSQP()
            self.m_.setup(Pt, data.q, self.A, osqp_l, osqp_u, **OSQP_SETTINGS)
            if cache is not None:
                cache[key] = (Pt.indptr.copy(), Pt.indices.copy(), self.A.indptr.copy(),
                              self.A.indices.copy(), self.m_)
        self._tl = None
        self.n_cert_ok = 0
        self.n_cert_unverified = 0

    # --------------------------------------------------------------------------
    def set_time_limit(self, seconds):
        """Limit the wall time of the next OSQP solves (None = no limit)."""
        t = 0.0 if seconds is None else max(1e-4, float(seconds))
        if t != self._tl:
            self.m_.update_settings(time_limit=t)
            self._tl = t

    def _bounds(self, bl, bu):
        L = self.L.copy()
        U = self.U.copy()
        L[self.brows] = bl
        U[self.brows] = bu
        return L, U

    def dual_bound(self, x, y, L, U, cert=False, Ax=None):
        """Valid lower bound from any dual vector ``y`` (see module docstring); ``Ax``: the
        rows' values A x if the caller has them.

        With ``cert=True``, ``y`` is a primal infeasibility certificate and the
        return value is ``-h(y) - |r|_1 R`` (positive => infeasibility proven).
        """
        y = y.copy()
        if cert:
            # A certificate's test is positively homogeneous in y (h and |A^T y|_1 scale with
            # it): scale it to max |y| = 1 so that a huge ray (a solver's ~1e300) cannot
            # overflow to inf - inf; a non-finite y proves nothing.
            scale = float(np.max(np.abs(y))) if y.size else 0.0
            if not np.isfinite(scale):
                return -np.inf
            if scale > 0.0:
                y /= scale
        Linf = ~np.isfinite(L)
        Uinf = ~np.isfinite(U)
        y[(Uinf & (y > 0)) | (Linf & (y < 0))] = 0.0
        if cert:
            r = self._ATy(y)
        else:
            Px = self._Px(x)
            r = Px + self.data.q + self._ATy(y)
        j = self.bounded
        rows = self.row_of[j]
        yr = y[rows]
        ynew = yr - r[j]
        ynew = np.where(Uinf[rows], np.minimum(ynew, 0.0), ynew)
        ynew = np.where(Linf[rows], np.maximum(ynew, 0.0), ynew)
        r[j] += ynew - yr
        y[rows] = ynew
        Lf = np.where(Linf, 0.0, L)
        Uf = np.where(Uinf, 0.0, U)
        # h(y) = sum of y_i U_i over y_i > 0 and of y_i L_i over y_i < 0 (the other terms
        # are zeros, which leave each sum as it is).
        h = float((np.maximum(y, 0.0) * Uf).sum() + (np.minimum(y, 0.0) * Lf).sum())
        R = 10.0 * (1.0 + (float(np.abs(x).max()) if x is not None and x.size else 0.0))
        pen = float(np.abs(r).sum()) * R
        if cert:
            return -h - pen
        fx = self._obj(x, Px)
        return fx + float(y @ (self._Ax(x) if Ax is None else Ax)) - h - pen

    # Matrix products of the dual bound (sparse here; the dense engine overrides them).
    def _ATy(self, y):
        return self.AT @ y

    def _Px(self, x):
        return self.P @ x

    def _Ax(self, x):
        return self.A @ x

    def _obj(self, x, Px=None):
        """The node QP's cost at x (``Px``: P x if the caller has it)."""
        return self.data.objective(x)

    def solve(self, bl, bu, x0=None, y0=None, retry=True):
        """Solve the node QP. Returns (kind, x, y, lb) with kind in
        {'ok', 'approx', 'infeasible', 'unbounded', 'error'}."""
        L, U = self._bounds(bl, bu)
        self.m_.update(l=np.clip(L, -_BIG, _BIG), u=np.clip(U, -_BIG, _BIG))
        if x0 is not None:
            if y0 is not None:
                self.m_.warm_start(x=x0, y=y0)
            else:
                self.m_.warm_start(x=x0)
        res = _quiet_solve(self.m_)
        st = res.info.status_val
        if st in _PINF_INACC and retry:
            self.m_.warm_start(x=np.zeros(self.n), y=np.zeros(self.A.shape[0]))
            self.m_.update_settings(max_iter=100000)
            res = _quiet_solve(self.m_)
            self.m_.update_settings(max_iter=OSQP_SETTINGS["max_iter"])
            st = res.info.status_val
        if st in _PINF or st in _PINF_INACC:
            cert = np.asarray(res.prim_inf_cert, dtype=float)
            if np.all(np.isfinite(cert)) and self.dual_bound(None, cert, L, U, cert=True) > 0:
                self.n_cert_ok += 1
                return "infeasible", None, None, float("inf")
            if retry:  # certificate not verified: re-solve with tighter detection
                self.m_.update_settings(eps_prim_inf=1e-9, max_iter=100000)
                try:
                    return self.solve(bl, bu, x0, y0, retry=False)
                finally:
                    self.m_.update_settings(eps_prim_inf=OSQP_SETTINGS["eps_prim_inf"],
                                            max_iter=OSQP_SETTINGS["max_iter"])
            self.n_cert_unverified += 1
            return "infeasible", None, None, float("inf")
        if st in _DINF:
            return "unbounded", None, None, -float("inf")
        if st in _SOLVED or st in _APPROX:
            x = np.asarray(res.x, dtype=float).copy()
            y = np.asarray(res.y, dtype=float).copy()
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
                return "error", None, None, -float("inf")
            lb = self.dual_bound(x, y, L, U)
            return ("ok" if st in _SOLVED else "approx"), x, y, lb
        return "error", None, None, -float("inf")

    def fixed_solve(self, xb, x0=None, y0=None):
        """Solve with all binaries fixed to ``xb``; return (x, cost, lb) or None."""
        kind, x, y, lb = self.solve(xb, xb, x0, y0)
        if kind in ("infeasible", "unbounded", "error"):
            return None, kind, lb
        x[self.data.binary] = xb
        viol = self.data.max_violation(x)
        if viol > FEAS_TOL:
            self.m_.update_settings(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000)
            try:
                kind, x2, y2, lb2 = self.solve(xb, xb, x, y)
            finally:
                self.m_.update_settings(eps_abs=OSQP_SETTINGS["eps_abs"],
                                        eps_rel=OSQP_SETTINGS["eps_rel"],
                                        max_iter=OSQP_SETTINGS["max_iter"])
            if x2 is None:
                return None, kind, lb
            x2[self.data.binary] = xb
            if self.data.max_violation(x2) > FEAS_TOL:
                return None, "infeasible_point", max(lb, lb2)
            x, y, lb = x2, y2, max(lb, lb2)
        return (x, y), self.data.objective(x), lb
