"""Condensed formulation: eliminate continuous variables through equalities.

Given the canonical problem (:class:`~aimpc_drake.solvers.extract.MiqpData`),
the equality rows ``E x = e`` (rows with ``l == u``) are used to express a set
``S`` of *continuous* variables as an affine function of the others
``N`` (all binaries stay in ``N``)::

    x = T z + t,      z = x[N]

``S`` and the eliminating rows ``R`` are chosen by two QR factorisations with
column pivoting (``E_c^T`` to pick independent rows, then ``E_c[R]`` to pick
well-conditioned columns), so ``E[R, S]`` is square and invertible.  The cost
and all remaining rows are substituted; the bounds of eliminated variables
become general rows of the condensed problem.  For MPC this removes the state
variables defined by the dynamics, leaving inputs, slacks and binaries.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from .extract import MiqpData

__all__ = ["Condensed", "condense"]


class Condensed:
    """A condensed problem and the map back to the full variables.

    Attributes
    ----------
    data : MiqpData
        Problem in the reduced variables ``z``.
    T : numpy.ndarray
        ``(n, n_z)`` matrix of the affine map ``x = T z + t``.
    t : numpy.ndarray
        ``(n,)`` offset.
    keep : numpy.ndarray
        Indices ``N`` of the full variables kept as ``z``.
    eliminated : numpy.ndarray
        Indices ``S`` of the eliminated variables.
    """

    def __init__(self, data, T, t, keep, eliminated):
        self.data = data
        self.T = T
        self.t = t
        self.keep = keep
        self.eliminated = eliminated

    def recover(self, z):
        """Full ``x`` from a condensed solution ``z``."""
        return self.T @ np.asarray(z, dtype=float) + self.t

    def reduce(self, x):
        """Condensed ``z`` from a full vector ``x`` (for warm starts)."""
        return np.asarray(x, dtype=float)[self.keep]


def _rank(Rdiag, tol_rel=1e-10):
    d = np.abs(Rdiag)
    if d.size == 0 or d[0] == 0.0:
        return 0
    return int(np.sum(d > tol_rel * d[0]))


def condense(data: MiqpData, drop_tol: float = 1e-13, pivots=None) -> Condensed:
    """Build the condensed formulation of ``data``.

    Parameters
    ----------
    data : MiqpData
        Full problem.
    drop_tol : float, optional
        Relative threshold below which entries of the transformed matrices are
        set to zero.
    pivots : tuple, optional
        ``(R, S)`` from a previous call (``Condensed.pivots``) on a program of
        the same structure; reused (skipping the QR factorisations) if
        ``E[R, S]`` is still well conditioned.

    Returns
    -------
    Condensed
        If there are no usable equalities, ``T`` is the identity (nothing is
        eliminated).
    """
    n = data.n
    A = data.A.toarray() if sp.issparse(data.A) else np.asarray(data.A)
    eq = np.flatnonzero(np.isfinite(data.l) & (data.l == data.u))
    is_bin = np.zeros(n, dtype=bool)
    is_bin[data.binary] = True
    cont = np.flatnonzero(~is_bin)
    # continuous columns that are fixed by bounds are not worth eliminating, but
    # they are harmless; keep all continuous columns as candidates.
    S = np.zeros(0, dtype=np.int64)
    R = np.zeros(0, dtype=np.int64)
    reuse = False
    if pivots is not None:
        R0, S0 = pivots
        if R0.size and np.all(np.isin(R0, eq)) and not np.any(is_bin[S0]):
            blk = A[np.ix_(R0, S0)]
            try:
                reuse = np.linalg.cond(blk) < 1e10
            except np.linalg.LinAlgError:
                reuse = False
            if reuse:
                R, S = R0, S0
    if eq.size and cont.size and not reuse:
        Ec = A[np.ix_(eq, cont)]
        _, Rr, prow = sla.qr(Ec.T, mode="economic", pivoting=True)
        r = _rank(np.diag(Rr))
        if r:
            rows = prow[:r]
            _, Rc, pcol = sla.qr(Ec[rows], mode="economic", pivoting=True)
            r2 = _rank(np.diag(Rc))
            rows = rows[:r2] if r2 < r else rows
            if r2 < r:  # re-pick rows for the reduced rank (degenerate case)
                _, Rc, pcol = sla.qr(Ec[rows], mode="economic", pivoting=True)
            R = eq[rows]
            S = cont[pcol[:len(rows)]]
    keepmask = np.ones(n, dtype=bool)
    keepmask[S] = False
    N = np.flatnonzero(keepmask)
    T = np.zeros((n, N.size))
    T[N, np.arange(N.size)] = 1.0
    t = np.zeros(n)
    if S.size:
        ERS = A[np.ix_(R, S)]
        ERN = A[np.ix_(R, N)]
        lu = sla.lu_factor(ERS)
        T[S, :] = -sla.lu_solve(lu, ERN)
        t[S] = sla.lu_solve(lu, data.l[R])
        T[np.abs(T) < drop_tol * max(1.0, np.abs(T).max())] = 0.0
    P = data.P.toarray() if sp.issparse(data.P) else np.asarray(data.P)
    Pz = T.T @ P @ T
    Pz = 0.5 * (Pz + Pz.T)
    Pt = P @ t
    qz = T.T @ (Pt + data.q)
    cz = float(0.5 * t @ Pt + data.q @ t + data.c)
    # rows: all original rows except the eliminating ones
    rest = np.setdiff1d(np.arange(data.m), R)
    Ar = A[rest] @ T
    off = A[rest] @ t
    lr = data.l[rest] - off
    ur = data.u[rest] - off
    # bounds of eliminated variables become rows
    fin = np.isfinite(data.xl[S]) | np.isfinite(data.xu[S])
    Sb = S[fin]
    Ab = T[Sb]
    lb_ = data.xl[Sb] - t[Sb]
    ub_ = data.xu[Sb] - t[Sb]
    Az = np.vstack([Ar, Ab])
    lz = np.concatenate([lr, lb_])
    uz = np.concatenate([ur, ub_])
    scale = max(1.0, np.abs(Az).max()) if Az.size else 1.0
    Az[np.abs(Az) < drop_tol * scale] = 0.0
    # drop rows that became empty and are satisfied by 0
    empty = ~np.any(Az != 0.0, axis=1)
    ok0 = (lz <= 1e-9 * (1 + np.abs(lz))) & (uz >= -1e-9 * (1 + np.abs(uz)))
    keep_rows = ~(empty & ok0)
    Az, lz, uz = Az[keep_rows], lz[keep_rows], uz[keep_rows]
    bin_z = np.flatnonzero(is_bin[N])
    cd = MiqpData(P=sp.csc_matrix(Pz), q=qz, c=cz, A=sp.csc_matrix(Az), l=lz, u=uz,
                  xl=data.xl[N].copy(), xu=data.xu[N].copy(), binary=bin_z)
    out = Condensed(cd, T, t, N, S)
    out.pivots = (R, S)
    return out
