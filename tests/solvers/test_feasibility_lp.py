"""The persistent HiGHS feasibility LP behind DAQP's infeasibility verdicts gives linprog's
verdict, whatever the order of the bound changes (its simplex starts from the last basis)."""

import numpy as np
import pytest
from scipy.optimize import linprog

from aimpc_drake.solvers import daqp_qp


def _linprog_infeasible(A, L, U) -> bool:
    up, lo = np.isfinite(U), np.isfinite(L)
    A_ub = np.vstack([A[up], -A[lo]])
    b_ub = np.concatenate([U[up], -L[lo]])
    res = linprog(np.zeros(A.shape[1]), A_ub=A_ub, b_ub=b_ub,
                  bounds=[(None, None)] * A.shape[1], method="highs")
    return res.status == 2


@pytest.mark.skipif(not daqp_qp.HAVE_HIGHS_CORE, reason="scipy without its HiGHS core")
def test_feasibility_lp_matches_linprog_over_a_sequence_of_bounds():
    rng = np.random.default_rng(3)
    m, n = 40, 8
    A = rng.normal(size=(m, n))
    lp = daqp_qp._FeasibilityLp(A)
    verdicts = []
    for _ in range(60):
        x = rng.normal(size=n)
        ax = A @ x
        L = ax - rng.uniform(0.0, 1.0, m)
        U = ax + rng.uniform(0.0, 1.0, m)
        L[rng.random(m) < 0.3] = -np.inf
        U[rng.random(m) < 0.3] = np.inf
        if rng.random() < 0.5:   # an infeasible pair: row i and a copy with shifted bounds
            i = int(rng.integers(m))
            A2 = A.copy()
            lp2 = daqp_qp._FeasibilityLp(np.vstack([A2, A2[i]]))
            L2, U2 = np.append(L, ax[i] + 2.0), np.append(U, ax[i] + 3.0)
            U2[i] = ax[i] + 1.0
            assert lp2.infeasible(L2, U2) is True
        got = lp.infeasible(L, U)
        assert got is _linprog_infeasible(A, L, U) or got is None
        verdicts.append(got)
        # and a contradictory version of the same rows
        Lc, Uc = L.copy(), U.copy()
        j = int(rng.integers(m))
        Lc[j], Uc[j] = 5.0, 4.0 + 0.5 * rng.random()   # L > U: no x
        assert lp.infeasible(Lc, Uc) in (True, None)
    assert verdicts.count(False) >= 50   # the sequence was mostly feasible


def _node(A_rows, xl, xu, L, U):
    """A DaqpQP-like object with rows A_rows and a box given as identity bound rows."""
    n = A_rows.shape[1]
    q = daqp_qp.DaqpQP.__new__(daqp_qp.DaqpQP)
    q._Adense = np.vstack([A_rows, np.eye(n)])
    q._cache, q.n = {}, n
    q.bounded = np.arange(n)
    q.row_of = A_rows.shape[0] + np.arange(n)
    return q, np.concatenate([L, xl]), np.concatenate([U, xu])


def test_row_proof_agrees_with_the_lp_and_never_claims_a_feasible_node():
    rng = np.random.default_rng(5)
    proven = 0
    for _ in range(200):
        m, n = 6, 4
        A = rng.normal(size=(m, n)) * rng.choice([1.0, 1e3], size=(m, 1))
        xl, xu = -rng.uniform(0, 2, n), rng.uniform(0, 2, n)
        x = rng.uniform(xl, xu)
        L = A @ x - rng.uniform(0, 1, m)
        U = A @ x + rng.uniform(0, 1, m)
        if rng.random() < 0.5:   # push one row's range past what the box allows
            i = int(rng.integers(m))
            reach = np.maximum(A[i], 0) @ xu + np.minimum(A[i], 0) @ xl
            L[i], U[i] = reach + rng.choice([1e-12, 1e-3, 1.0]), reach + 5.0
        q, LL, UU = _node(A, xl, xu, L, U)
        got = q._row_infeasible(LL, UU)
        if got:
            proven += 1
            assert _linprog_infeasible(q._Adense, LL, UU)
    assert proven > 25   # the clear misses (the 1e-12 ones are left to the LP)


@pytest.mark.skipif(not daqp_qp.HAVE_DAQP, reason="daqp not installed")
def test_daqp_workspace_and_soft_certificate_agree_with_linprog():
    """One DaqpQP over a sequence of row bounds (its workspace reused): each node's verdict is
    linprog's; every infeasible node is proven, the soft-row certificate never claims a
    feasible node, and it proves most of the infeasible ones by itself (no HiGHS)."""
    import scipy.sparse as sp

    from aimpc_drake.solvers.extract import MiqpData

    rng = np.random.default_rng(11)
    m, n = 30, 6
    A = rng.normal(size=(m, n))
    M = rng.normal(size=(n, n))
    data = MiqpData(P=sp.csc_matrix(M @ M.T + np.eye(n)), q=rng.normal(size=n), c=0.0,
                    A=sp.csc_matrix(A), l=np.full(m, -np.inf), u=np.full(m, np.inf),
                    xl=np.full(n, -3.0), xu=np.full(n, 3.0), binary=np.zeros(0, int))
    qp = daqp_qp.DaqpQP(data, {})
    soft, n_inf = 0, 0
    for it in range(80):
        x = rng.uniform(-2, 2, n)
        L = A @ x - rng.uniform(0.0, 1.0, m)
        U = A @ x + rng.uniform(0.0, 1.0, m)
        L[rng.random(m) < 0.4] = -np.inf
        if it % 2:   # two rows whose bounds are far enough out that often no x meets both
            i, j = rng.choice(m, 2, replace=False)
            L[i], U[i] = A[i] @ x + 0.5, np.inf
            L[j], U[j] = -np.inf, A[j] @ x - 0.5
        full_L = np.concatenate([L, data.xl])
        full_U = np.concatenate([U, data.xu])
        truth = _linprog_infeasible(np.vstack([A, np.eye(n)]), full_L, full_U)
        qp.L, qp.U = full_L, full_U
        kind, z, _, lb = qp.solve(np.zeros(0), np.zeros(0))
        sense = np.zeros(m + n, np.int32)
        by_soft = qp._soft_certificate(full_L, full_U, sense)
        assert not (by_soft and not truth)
        assert (kind == "infeasible") == truth
        if truth:
            n_inf += 1
            soft += by_soft
        else:
            assert np.all(A @ z >= L - 1e-6) and np.all(A @ z <= U + 1e-6)
            assert lb <= 0.5 * z @ (M @ M.T + np.eye(n)) @ z + data.q @ z + 1e-6
    assert n_inf >= 10 and soft >= 0.8 * n_inf
