"""K-NV joint MIQPs solved exactly: both branch-and-bounds against exhaustive enumeration.

Small horizons (N = 2..3) keep the enumeration exhaustive: every binary assignment the
program's binary-only rows allow is fixed and its QP solved with Clarabel
(aimpc_drake/solvers/merge_instances.py).  The structured search (lane sequence, then the slot among the
target lane's NVs, implied binaries propagated) must find the enumeration's optimum or prove
infeasibility; so must the generic tree on the same programs.
"""

import numpy as np
import pytest

from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import available_backends, extract, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from aimpc_drake.solvers.merge_instances import enumerate_optimum, random_state, rollout

SC = load_scenario("A")


def _miqp(lanes, N=3, mode="joint", scenario=SC):
    sc = scenario.replace(ego_mpc={"N": N})
    return JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0] * len(lanes), mode,
                     nv_lanes=lanes)


def _check_against_enumeration(m, st, res):
    """Whether the instance was feasible; asserts the result is the enumeration's."""
    best, count = enumerate_optimum(m, st["ul_applied"])
    assert count >= 8  # the enumeration is not vacuous (8: one lane sequence and mu forced)
    if not np.isfinite(best):
        assert res.status == "infeasible", res.detail
        return False
    assert res.status == "optimal", res.detail
    assert res.get_optimal_cost() == pytest.approx(best, rel=1e-6, abs=1e-6)
    data = extract(m.prog)
    assert data.max_violation(res.get_x_val()) <= 1e-6
    assert data.objective(res.get_x_val()) == pytest.approx(res.get_optimal_cost(), rel=1e-9)
    return True


def _merge_state(rng, m):
    """The ego beside a gap of the target lane: lane-1 NVs around it, so that the slot choice
    matters (random_state draws the rest)."""
    st = random_state(rng, m)
    X = st["x_nv"]
    lane1 = list(m.in_lane)
    g = int(rng.integers(0, len(lane1) + 1))  # the gap the ego sits in
    s = st["x_ego"][0] + (m.d_safe * 0.6) * (len(lane1) - g)
    for pos, i in enumerate(lane1):
        X[i, 0] = s - pos * (m.d_nv + rng.uniform(1.0, 8.0)) + rng.uniform(-2.0, 2.0)
        X[i, 1] = st["x_ego"][1] + rng.uniform(-2.0, 2.0)
    st["nv_s_ref0"] = X[:, 0] - m.nv_v_refs * st["t0"]
    return st


CASES = [((1, 1), "joint", 1), ((1, 1), "cv", 3), ((1, 1, 2), "joint", 4),
         ((1, 2, 1, 2), "joint", 6), ((2, 1), "cv", 8)]
MORE_CASES = [((1,), "joint", 0), ((1, 1), "joint", 2), ((1, 1, 2), "ca", 5),
              ((2,), "joint", 7)]


def _structured_against_enumeration(lanes, mode, seed, draws):
    m = _miqp(lanes, mode=mode)
    rng = np.random.default_rng(seed)
    handler = StructuredMergeBnb(m)
    feasible = 0
    for draw in range(draws):
        st = (_merge_state if draw % 2 else random_state)(rng, m)
        if mode != "joint":
            st["alpha"] = None
        res = solve(m.prog, backend="bnb", structured=handler.bound(m.update(**st)))
        assert "structured" in res.detail
        feasible += _check_against_enumeration(m, st, res)
    return feasible


@pytest.mark.parametrize("lanes,mode,seed", CASES)
def test_structured_bnb_is_exact_on_k_nv_programs(lanes, mode, seed):
    assert _structured_against_enumeration(lanes, mode, seed, draws=2) >= 1


@pytest.mark.slow
@pytest.mark.parametrize("lanes,mode,seed", CASES + MORE_CASES)
def test_structured_bnb_is_exact_on_more_k_nv_programs(lanes, mode, seed):
    _structured_against_enumeration(lanes, mode, seed + 1000, draws=6)


@pytest.mark.parametrize("lanes,seed", [((1, 1, 2), 12)])
def test_generic_bnb_is_exact_on_k_nv_programs(lanes, seed):
    m = _miqp(lanes)
    rng = np.random.default_rng(seed)
    for _ in range(2):
        st = _merge_state(rng, m)
        m.update(**st)
        res = solve(m.prog, backend="bnb")  # no structured handler: the generic tree
        assert "structured" not in res.detail
        _check_against_enumeration(m, st, res)


def test_short_cars_branch_per_step_with_two_nvs():
    """Cars of 1 m: sides may flip between steps, so the search branches per step and NV."""
    sc = SC.replace(vehicle={"length_m": 1.0}, ego_mpc={"gap_m": 0.2})
    m = _miqp((1, 1), N=3, scenario=sc)
    rng = np.random.default_rng(21)
    unlinked = 0
    for _ in range(1):
        st = _merge_state(rng, m)
        upd = m.update(**st)
        res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
        unlinked += not upd.side_link.all()
        _check_against_enumeration(m, st, res)
    assert unlinked >= 1  # per-step sides were in play


@pytest.mark.slow
@pytest.mark.parametrize("lanes,N,seed", [((1, 1, 1), 3, 100), ((1, 1, 1), 3, 101),
                                          ((1, 1, 1, 1), 2, 102), ((1, 1, 1, 1), 2, 103)])
def test_structured_bnb_is_exact_with_three_and_four_target_lane_nvs(lanes, N, seed):
    m = _miqp(lanes, N=N)
    rng = np.random.default_rng(seed)
    for draw in range(2):
        st = (_merge_state if draw else random_state)(rng, m)
        res = solve(m.prog, backend="bnb",
                    structured=StructuredMergeBnb(m).bound(m.update(**st)))
        _check_against_enumeration(m, st, res)


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy unusable")
@pytest.mark.parametrize("lanes,N", [((1, 1), 6), ((1, 1, 2), 15)])
def test_structured_bnb_matches_gurobipy(lanes, N):
    """Another MIQP solver on the same K-NV programs (condensed by the seam where the pip
    licence's size limit needs it): same status, same optimum."""
    m = _miqp(lanes, N=N)
    rng = np.random.default_rng(31 + N)
    handler = StructuredMergeBnb(m)
    compared = 0
    for draw in range(4):
        st = (_merge_state if draw % 2 else random_state)(rng, m)
        upd = m.update(**st)
        r1 = solve(m.prog, backend="bnb", structured=handler.bound(upd))
        r2 = solve(m.prog, backend="gurobipy")
        if r2.status == "error":  # the licence refused even the condensed model
            continue
        assert r1.status == r2.status, (r1.detail, r2.detail)
        if r1.status == "optimal":
            assert r1.get_optimal_cost() == pytest.approx(r2.get_optimal_cost(), rel=1e-6,
                                                          abs=1e-6)
            assert r1.mip_gap <= 1e-6
            compared += 1
    assert compared >= 1


def _closed_loop_against_enumeration(lanes, seed, steps, check_every):
    m = _miqp(lanes)
    rng = np.random.default_rng(seed)
    insts = rollout(m, rng, steps)
    handler = StructuredMergeBnb(m)
    feasible = 0
    for inst in insts[::check_every]:
        st = {k: (np.array(v) if isinstance(v, list) else v) for k, v in inst.items()}
        res = solve(m.prog, backend="bnb", structured=handler.bound(m.update(**st)))
        feasible += _check_against_enumeration(m, st, res)
    return feasible


def test_structured_bnb_is_exact_on_closed_loop_like_k_nv_programs():
    """States of a receding-horizon rollout (the NVs nearly as predicted), K = 2 and 3."""
    assert _closed_loop_against_enumeration((1, 1), 41, steps=12, check_every=6) >= 1
    assert _closed_loop_against_enumeration((1, 1, 2), 42, steps=12, check_every=6) >= 1


@pytest.mark.slow
@pytest.mark.parametrize("lanes,seed", [((1,), 50), ((1, 1), 51), ((1, 1, 2), 52),
                                        ((1, 1, 1), 53), ((1, 1, 2, 2), 54)])
def test_structured_bnb_is_exact_on_more_closed_loop_like_programs(lanes, seed):
    _closed_loop_against_enumeration(lanes, seed, steps=20, check_every=2)
