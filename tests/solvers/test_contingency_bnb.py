"""The contingency MIQP and its structured branch-and-bound stay exact.

* Exhaustive enumeration on small N: every binary assignment of every branch that its own
  binary-only rows allow, each branch's QP with its bits fixed (Clarabel), and every tuple of
  assignments whose sum of per-branch values (a lower bound: the coupling rows dropped) can
  still beat the best is solved as the composite QP with all bits fixed.  The minimum must be
  the structured search's cost; an empty enumeration must be its "infeasible".
* gurobipy on the composite program (full form at small N).
* The formulation: shared first input, the fixed hypotheses' trajectories, the cost as the
  belief-weighted sum of the branches' costs, and the program without a target NV equal to
  the joint MIQP.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from aimpc_drake.formulations.contingency import (
    FIXED,
    HYPOTHESES,
    ContingencyMiqp,
    hypothesis_rollout,
    target_nv,
)
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import ContingencyParams, load_scenario
from aimpc_drake.solvers import available_backends, extract, solve
from aimpc_drake.solvers.contingency_bnb import StructuredContingencyBnb
from aimpc_drake.solvers.extract import MiqpData
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from aimpc_drake.solvers.merge_instances import FixedBinaryQp, assignments, random_state

SC = load_scenario("A")


def _cm(N, lanes=(1,), **kw):
    sc = SC.replace(ego_mpc={"N": N})
    return ContingencyMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0] * len(lanes),
                           nv_lanes=lanes, **kw)


def _state(rng, cm, beside=True):
    """A random state, the target-lane NVs beside the ego (the slot choice matters)."""
    st = random_state(rng, cm.base)
    if beside:
        for i in cm.in_lane:
            st["x_nv"][i, 0] = st["x_ego"][0] + rng.uniform(-8, 8) - 14.0 * i
            st["x_nv"][i, 1] = st["x_ego"][1] + rng.uniform(-2, 2)
    st["belief"] = rng.dirichlet(np.ones(3)) * 0.85 + 0.05
    return st


def _block(data, lo, hi, with_c):
    """The composite data restricted to columns [lo, hi) and the rows only they touch."""
    A = data.A.tocsr()
    cols = np.arange(data.n)
    inside = (cols >= lo) & (cols < hi)
    touch_out = np.asarray(abs(A[:, ~inside]).sum(axis=1)).ravel() > 0
    rows = np.flatnonzero(~touch_out)
    P = data.P.tocsc()[lo:hi, lo:hi]
    assert abs(data.P.tocsc()[lo:hi, :][:, ~inside]).sum() == 0   # block-diagonal cost
    b = data.binary[(data.binary >= lo) & (data.binary < hi)] - lo
    return MiqpData(P=sp.csc_matrix(P), q=data.q[lo:hi], c=data.c if with_c else 0.0,
                    A=sp.csc_matrix(A[rows][:, lo:hi]), l=data.l[rows], u=data.u[rows],
                    xl=data.xl[lo:hi], xu=data.xu[lo:hi], binary=b)


def enumerate_contingency(cm, ul_applied):
    """(optimal cost or inf, tuples solved) of the composite program as updated."""
    data = extract(cm.prog)
    nb = cm.n_branch_vars
    lists, ul0 = [], []
    for h, b in enumerate(cm.branches):
        dh = _block(data, h * nb, (h + 1) * nb, h == 0)
        qp = FixedBinaryQp(dh)
        pos = {j: i for i, j in enumerate(dh.binary)}
        i_ul0 = pos[b._slices["ul"].start]
        vals = []
        for bits in assignments(b, dh, ul_applied):
            v = qp.cost(bits)
            if np.isfinite(v):
                vals.append((v, bits.copy()))
        vals.sort(key=lambda t: t[0])
        lists.append(vals)
        ul0.append(i_ul0)
    full = FixedBinaryQp(data)
    best, solved = np.inf, 0
    if not all(lists):
        return best, solved
    lo = [lst[0][0] for lst in lists]
    for v0, b0 in lists[0]:
        if v0 + lo[1] + lo[2] >= best:
            break
        for v1, b1 in lists[1]:
            if v0 + v1 + lo[2] >= best:
                break
            if b1[ul0[1]] != b0[ul0[0]]:
                continue
            for v2, b2 in lists[2]:
                if v0 + v1 + v2 >= best:
                    break
                if b2[ul0[2]] != b0[ul0[0]]:
                    continue
                solved += 1
                best = min(best, full.cost(np.concatenate([b0, b1, b2])))
    return best, solved


def _check(cm, st, res, best):
    if not np.isfinite(best):
        assert res.status == "infeasible", res.detail
        return False
    assert res.status == "optimal", res.detail
    assert res.get_optimal_cost() == pytest.approx(best, rel=1e-6, abs=1e-6)
    data = extract(cm.prog)
    assert data.max_violation(res.get_x_val()) <= 1e-6
    return True


@pytest.mark.parametrize("lanes,seed", [((1,), 0),
                                        pytest.param((1, 1), 1, marks=pytest.mark.slow)])
def test_contingency_bnb_matches_exhaustive_enumeration(lanes, seed):
    cm = _cm(3, lanes)
    bb = StructuredContingencyBnb(cm)
    rng = np.random.default_rng(seed)
    feasible = 0
    for draw in range(2):
        st = _state(rng, cm)
        cu = cm.update(**st)
        res = solve(cm.prog, backend="bnb", structured=bb.bound(cu))
        assert "contingency bnb" in res.detail
        best, solved = enumerate_contingency(cm, st["ul_applied"])
        assert solved >= 1 or not np.isfinite(best)
        feasible += _check(cm, st, res, best)
    assert feasible >= 1


@pytest.mark.slow
@pytest.mark.parametrize("lanes,seed", [((1,), 10), ((1,), 11), ((1, 1), 12), ((1, 2), 13),
                                        ((1, 1, 2), 14)])
def test_contingency_bnb_matches_more_enumeration(lanes, seed):
    cm = _cm(3, lanes)
    bb = StructuredContingencyBnb(cm)
    rng = np.random.default_rng(seed)
    for draw in range(4):
        st = _state(rng, cm, beside=draw % 2 == 0)
        res = solve(cm.prog, backend="bnb", structured=bb.bound(cm.update(**st)))
        _check(cm, st, res, enumerate_contingency(cm, st["ul_applied"])[0])


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy not usable")
@pytest.mark.parametrize("lanes,N,seed,draws", [((1,), 5, 3, 3),
                                                pytest.param((1, 1), 4, 4, 3,
                                                             marks=pytest.mark.slow),
                                                pytest.param((1,), 6, 5, 8,
                                                             marks=pytest.mark.slow)])
def test_contingency_bnb_matches_gurobipy(lanes, N, seed, draws):
    cm = _cm(N, lanes)
    bb = StructuredContingencyBnb(cm)
    rng = np.random.default_rng(seed)
    for _ in range(draws):
        st = _state(rng, cm)
        res = solve(cm.prog, backend="bnb", structured=bb.bound(cm.update(**st)))
        ref = solve(cm.prog, backend="gurobipy")
        assert res.status == ref.status, (res.detail, ref.detail)
        if ref.is_success():
            assert res.get_optimal_cost() == pytest.approx(ref.get_optimal_cost(), rel=1e-5,
                                                           abs=1e-5)


def test_branches_share_the_first_input_and_follow_their_hypotheses():
    cm = _cm(8)
    bb = StructuredContingencyBnb(cm)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(6):
        st = _state(rng, cm)
        cu = cm.update(**st)
        res = solve(cm.prog, backend="bnb", structured=bb.bound(cu))
        if not res.is_success():
            continue
        checked += 1
        cp = cm.unpack_all(res.get_x_val(), st["t0"], cu.belief, cu.target)
        first = cp.plans[0].ego_inputs[0]
        for h, plan in enumerate(cp.plans):
            np.testing.assert_allclose(plan.ego_inputs[0], first, atol=1e-7)
            if FIXED[h] and cu.target >= 0:
                np.testing.assert_allclose(plan.nv_states[cu.target], cu.nv_traj[h],
                                           atol=1e-6)
        # The cost is the belief-weighted sum of the branches' own program costs.
        J = [float(np.sum(b.prog.EvalBindings(b.prog.GetAllCosts(), cm.branch_x(cp.x, h))))
             for h, b in enumerate(cm.branches)]
        assert res.get_optimal_cost() == pytest.approx(float(np.dot(cu.belief, J)), rel=1e-9)
    assert checked >= 3


def test_without_a_target_lane_nv_the_program_is_the_joint_miqp():
    sc = SC.replace(ego_mpc={"N": 6})
    cm = ContingencyMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0], nv_lanes=(2,))
    jm = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0], "joint", nv_lanes=(2,))
    rng = np.random.default_rng(2)
    bb, mb = StructuredContingencyBnb(cm), StructuredMergeBnb(jm)
    for _ in range(3):
        st = _state(rng, cm, beside=False)
        bel = st.pop("belief")
        cu = cm.update(**st, belief=bel)
        assert cu.target == -1 and np.all(np.isnan(cu.nv_u))
        r1 = solve(cm.prog, backend="bnb", structured=bb.bound(cu))
        r2 = solve(jm.prog, backend="bnb", structured=mb.bound(jm.update(**st)))
        assert r1.status == r2.status
        if r2.is_success():
            assert r1.get_optimal_cost() == pytest.approx(r2.get_optimal_cost(), rel=1e-7)


def test_hypothesis_rollouts_are_admissible_and_distinct():
    sc = SC
    m = JointMiqp.from_scenario(sc)
    veh, cp = sc.vehicle, ContingencyParams()
    for v0 in (0.0, 8.0, 16.0, 19.5, 30.0):
        x0 = np.array([0.0, v0, 0.5])
        seen = {}
        for kind in ("indifferent", "contesting"):
            u, xs = hypothesis_rollout(kind, x0, 16.0, veh, m.models, 15, cp)
            assert np.all(u >= veh.u_min_m_s2)
            assert np.all(u <= np.array([veh.u_max(v) for v in xs[:-1, 1]]))
            assert np.all(xs[1:, 1] >= 0) and np.all(xs[1:, 1] <= veh.v_max_m_s)
            seen[kind] = xs
        if v0 < 16.0:   # the contesting NV is ahead of the indifferent one
            assert seen["contesting"][-1, 0] > seen["indifferent"][-1, 0] + 1.0
    with pytest.raises(ValueError, match="fixed ones"):
        hypothesis_rollout("rational", np.zeros(3), 16.0, veh, m.models, 3, cp)


def test_target_is_the_nearest_target_lane_nv_and_inputs_are_checked():
    assert target_nv(np.array([10.0, 0, 0, 0, 0]), np.array([[30.0, 0, 0], [12.0, 0, 0],
                                                            [9.0, 0, 0]]), (0, 1)) == 1
    assert target_nv(np.zeros(5), np.zeros((1, 3)), ()) == -1
    cm = _cm(4)
    st = _state(np.random.default_rng(0), cm)
    for bad in ([0.5, 0.5, 0.0], [0.2, 0.2, 0.2], [np.nan, 0.5, 0.5]):
        with pytest.raises(ValueError, match="belief"):
            cm.update(**{**st, "belief": bad})
    assert HYPOTHESES == ("rational", "indifferent", "contesting")
    with pytest.raises(ValueError, match="shared_steps"):
        _cm(4, params=ContingencyParams(shared_steps=5))


def test_after_the_cut_in_every_branch_is_the_joint_prediction():
    cm = _cm(4)
    st = _state(np.random.default_rng(3), cm)
    st["x_ego"][3] = 0.2
    assert cm.update(**st).target == 0
    st["x_ego"][3] = cm.base.l_in + 0.01
    cu = cm.update(**st)
    assert cu.target == -1 and np.all(np.isnan(cu.nv_u))


def test_two_shared_steps_are_exact():
    cm = _cm(5, params=ContingencyParams(shared_steps=2))
    bb = StructuredContingencyBnb(cm)
    rng = np.random.default_rng(9)
    for _ in range(2):
        st = _state(rng, cm)
        res = solve(cm.prog, backend="bnb", structured=bb.bound(cm.update(**st)))
        if "gurobipy" in available_backends():
            ref = solve(cm.prog, backend="gurobipy")
            assert res.status == ref.status
            if ref.is_success():
                assert res.get_optimal_cost() == pytest.approx(ref.get_optimal_cost(),
                                                               rel=1e-5)
        if res.is_success():
            cp = cm.unpack_all(res.get_x_val(), 0.0)
            for plan in cp.plans:
                np.testing.assert_allclose(plan.ego_inputs[:2], cp.plans[0].ego_inputs[:2],
                                           atol=1e-7)


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy not usable")
def test_closed_loop_instances_match_gurobipy():
    """The steps of a contingency closed loop (N = 6), each re-solved by gurobipy from the
    step record's inputs: the same status and cost."""
    from aimpc_drake.simulate import run_closed_loop
    sc = SC.replace(ego_mpc={"N": 6}, sim={"duration_s": 2.4})
    r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False)
    cm = ContingencyMiqp.from_scenario(sc)
    compared = 0
    for s in r.steps:
        if s.miqp_update is None:
            continue
        cm.update(**s.miqp_update.inputs())
        ref = solve(cm.prog, backend="gurobipy")
        assert ref.status == s.solver_status, (s.t, ref.detail, s.detail)
        if ref.is_success():
            compared += 1
            assert s.cost == pytest.approx(ref.get_optimal_cost(), rel=1e-5, abs=1e-5)
    assert compared >= 5


def test_time_limit_is_a_status_not_a_claim():
    cm = _cm(10)
    bb = StructuredContingencyBnb(cm)
    st = _state(np.random.default_rng(1), cm)
    res = solve(cm.prog, backend="bnb", time_limit_s=1e-6, structured=bb.bound(cm.update(**st)))
    assert res.status in ("time_limit_incumbent", "time_limit_no_incumbent")


def test_tuple_bounds_and_reused_certificates_are_valid():
    """The two pruning rules of the coupled search, checked where they act, on the first
    steps of closed loops (N = 15: scenarios B and hil, where the branches pull the shared
    inputs apart): the bound a tuple is queued under (its branches' leaf bounds plus the
    coupling gap on the shared inputs) never exceeds the bound of its own coupled QP, and every
    tuple that an earlier tuple's Farkas certificate proves infeasible is infeasible for an
    independent LP (scipy's linprog).  A wrong curvature or a misapplied certificate fails."""
    from scipy.optimize import linprog
    from aimpc_drake.simulate import run_closed_loop
    n_bounds = n_certs = 0
    for name in ("B", "hil"):
        sc = load_scenario(name).replace(sim={"duration_s": 0.8})
        r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False)
        cm = ContingencyMiqp.from_scenario(sc)
        bb = StructuredContingencyBnb(cm)
        bb.audit = []
        for s in r.steps:
            res = solve(cm.prog, backend="bnb",
                        structured=bb.bound(cm.update(**s.miqp_update.inputs())))
            assert res.status == s.solver_status == "optimal"
            assert res.get_optimal_cost() == pytest.approx(s.cost, rel=1e-9)
        for a in bb.audit:
            if a[0] == "bound" and a[2] == "ok":
                n_bounds += 1
                assert a[1] <= a[3] + 1e-6 * max(1.0, abs(a[3]))
            elif a[0] == "cert":
                n_certs += 1
                _, A, L, U = a
                up, lo = np.isfinite(U), np.isfinite(L)
                lp = linprog(np.zeros(A.shape[1]), A_ub=np.vstack([A[up], -A[lo]]),
                             b_ub=np.concatenate([U[up], -L[lo]]),
                             bounds=[(None, None)] * A.shape[1], method="highs")
                assert lp.status == 2
    assert n_bounds >= 30 and n_certs >= 5
