"""What a DaqpQP engine keeps between node QPs and between engines: a node answered by a solved
relaxation's optimum, and the workspace, dense H and definiteness verdict handed to the next
engine of the same rows and Hessian.  Each must give what a fresh engine computes."""

import numpy as np
import pytest
import scipy.sparse as sp

from aimpc_drake.solvers import daqp_qp
from aimpc_drake.solvers.extract import MiqpData

pytestmark = pytest.mark.skipif(not daqp_qp.HAVE_DAQP, reason="daqp not installed")


def _data(rng, m=24, n=6, q=None, P=None, A=None):
    A = sp.csc_matrix(rng.normal(size=(m, n))) if A is None else A
    if P is None:
        M = rng.normal(size=(n, n))
        P = sp.csc_matrix(M @ M.T + np.eye(n))
    return MiqpData(P=P, q=rng.normal(size=n) if q is None else q, c=0.0, A=A,
                    l=np.full(m, -np.inf), u=np.full(m, np.inf), xl=np.full(n, -3.0),
                    xu=np.full(n, 3.0), binary=np.zeros(0, int))


def _solve(qp, L, U):
    qp.L, qp.U = L.copy(), U.copy()
    return qp.solve(np.zeros(0), np.zeros(0))


def _fresh(data, L, U):
    """The node solved by an engine that has seen nothing else."""
    return _solve(daqp_qp.DaqpQP(data, None), L, U)


def test_a_node_inside_a_solved_relaxation_takes_its_optimum_and_nothing_else_does():
    rng = np.random.default_rng(3)
    data = _data(rng)
    qp = daqp_qp.DaqpQP(data, {})
    A = data.A.toarray()
    L0 = np.concatenate([np.full(A.shape[0], -np.inf), data.xl])
    U0 = np.concatenate([np.full(A.shape[0], np.inf), data.xu])
    kind, z0, _, lb0 = _solve(qp, L0, U0)
    assert kind == "ok"
    Az = A @ z0
    # Tighter rows that the relaxation's point keeps: its optimum and bound, no DAQP solve.
    L1, U1 = L0.copy(), U0.copy()
    L1[:5] = Az[:5] - 0.1
    U1[5:9] = Az[5:9] + 0.2
    kind, z1, _, lb1 = _solve(qp, L1, U1)
    assert qp.n_relaxed == 1 and kind == "ok"
    assert np.array_equal(z1, z0) and lb1 == lb0
    ref = _fresh(data, L1, U1)
    assert ref[0] == "ok"
    np.testing.assert_allclose(z1, ref[1], atol=1e-9)
    assert lb1 <= ref[3] + 1e-9 * max(1.0, abs(ref[3]))   # a valid bound of the tighter node
    # Tighter rows the point violates: solved (another point, a higher bound).
    L2 = L0.copy()
    L2[0] = Az[0] + 0.5
    kind, z2, _, lb2 = _solve(qp, L2, U0)
    assert qp.n_relaxed == 1
    ref = _fresh(data, L2, U0)
    assert kind == ref[0] and np.array_equal(z2, ref[1]) and lb2 == ref[3]
    # A node that loosens one bound is no subset of the relaxation, even where the point keeps
    # its rows: solved.
    L3, U3 = L1.copy(), U1.copy()
    U3[A.shape[0]] = np.inf   # the first variable's upper bound dropped
    _solve(qp, L3, U3)
    assert qp.n_relaxed == 1
    # A point outside a row by more than RELAXATION_FEAS_TOL is not taken.
    L4 = L0.copy()
    L4[2] = Az[2] + 100 * daqp_qp.RELAXATION_FEAS_TOL
    _solve(qp, L4, U0)
    assert qp.n_relaxed == 1


def test_engines_of_one_cache_reuse_the_workspace_and_h_and_match_fresh_engines():
    rng = np.random.default_rng(5)
    base = _data(rng)
    cache = {}
    m = base.A.shape[0]
    results = []
    for k in range(6):
        # The same A and P objects (the structured search keeps them while the NV weights stay),
        # a new cost vector each update; at k = 3 another Hessian.
        P = base.P if k != 3 else sp.csc_matrix(base.P.toarray() + np.eye(base.n))
        data = _data(rng, q=rng.normal(size=base.n), P=P, A=base.A)
        x = rng.uniform(-2, 2, base.n)
        Ax = base.A.toarray() @ x
        L = np.concatenate([Ax - rng.uniform(0, 1, m), data.xl])
        U = np.concatenate([Ax + rng.uniform(0, 1, m), data.xu])
        L[:m][rng.random(m) < 0.5] = -np.inf
        qp = daqp_qp.DaqpQP(data, cache)
        got = _solve(qp, L, U)
        ref = _fresh(data, L, U)
        assert got[0] == ref[0] == "ok"
        assert np.array_equal(got[1], ref[1]) and got[3] == ref[3]
        results.append(cache["daqp_model"]["model"])
        assert (cache["daqp_H"][0] is P) and np.array_equal(cache["daqp_H"][1], P.toarray())
    # One workspace for the updates with the first Hessian (k = 0, 1, 2), a new one at k = 3
    # and again at k = 4 (the Hessian changed back).
    assert results[0] is results[1] is results[2]
    assert results[3] is not results[2] and results[4] is not results[3]
    assert results[4] is results[5]


def test_interleaved_engines_sharing_a_workspace_each_solve_their_own_qp():
    """Two live engines of one cache with the same rows and Hessian but other cost vectors,
    solved in turn: the shared workspace always solves the asking engine's QP."""
    rng = np.random.default_rng(9)
    base = _data(rng)
    cache = {}
    m = base.A.shape[0]
    engines = [daqp_qp.DaqpQP(_data(rng, q=rng.normal(size=base.n), P=base.P, A=base.A), cache)
               for _ in range(2)]
    for it in range(6):
        e = engines[it % 2]
        x = rng.uniform(-2, 2, base.n)
        Ax = base.A.toarray() @ x
        L = np.concatenate([Ax - rng.uniform(0, 1, m), e.data.xl])
        U = np.concatenate([Ax + rng.uniform(0, 1, m), e.data.xu])
        got, ref = _solve(e, L, U), _fresh(e.data, L, U)
        assert got[0] == ref[0] == "ok"
        assert np.array_equal(got[1], ref[1]) and got[3] == ref[3]
    assert engines[0]._model is engines[1]._model   # one workspace served both
