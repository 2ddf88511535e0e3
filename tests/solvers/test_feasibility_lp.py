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
