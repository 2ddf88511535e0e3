"""A dense dual active-set QP engine (DAQP) with the interface of the OSQP node wrapper.

Used under the structured branch-and-bound (:mod:`aimpc_drake.solvers.merge_bnb`), whose node QPs are
small and dense (2N variables).  An active-set method returns the exact optimum of such a QP (to
round-off) in a few dozen pivots, where OSQP's ADMM needs hundreds of iterations and a polish.
Lower bounds stay rigorous: they are computed from DAQP's multipliers by the same dual-bound
formula as the OSQP path (:meth:`aimpc_drake.solvers.bnb._QP.dual_bound`), which is valid for any
multiplier vector.  OSQP remains available (``qp_engine="osqp"``) and is used when DAQP is not
installed.
"""

from __future__ import annotations

import numpy as np

from .bnb import _QP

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


class _NoSettings:
    """Stands in for OSQP's settings object (the active-set result is already exact)."""

    def update_settings(self, **_):
        pass


class DaqpQP(_QP):
    """``L <= [A; I_b] x <= U`` solved densely by DAQP; same attributes as `_QP`."""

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
        self._H = np.ascontiguousarray(self.P.toarray())
        self._f = np.ascontiguousarray(data.q, dtype=float)
        self.m_ = _NoSettings()
        self.reused = False
        self.n_cert_ok = 0
        self.n_cert_unverified = 0

    def set_time_limit(self, seconds):
        pass

    def solve(self, bl, bu, x0=None, y0=None, retry=True):
        L, U = self._bounds(bl, bu)
        if L.size != self._Adense.shape[0] or U.size != L.size:  # DAQP would read past them
            raise ValueError(f"DaqpQP: {L.size} row bounds for {self._Adense.shape[0]} rows")
        x, fval, exitflag, info = daqp.solve(
            self._H, self._f, self._Adense, np.clip(U, -_BIG, _BIG), np.clip(L, -_BIG, _BIG),
            np.zeros(L.size, dtype=np.int32))
        if exitflag in _EXIT_INFEASIBLE:
            return "infeasible", None, None, float("inf")
        if exitflag in _EXIT_UNBOUNDED:
            return "unbounded", None, None, -float("inf")
        if exitflag not in _EXIT_OPTIMAL:
            return "error", None, None, -float("inf")
        x = np.asarray(x, dtype=float).copy()
        y = np.asarray(info["lam"], dtype=float).copy()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            return "error", None, None, -float("inf")
        return "ok", x, y, self.dual_bound(x, y, L, U)
