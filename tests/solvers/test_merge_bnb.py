"""The structured branch-and-bound stays exact: enumeration and an independent solver agree.

* Exhaustive enumeration on small N: every assignment of the 4N binaries that the program's own
  linear rows on binaries allow (lane-command discipline, beta <= mu, monotone rho, forced
  bounds) is fixed and the remaining QP solved with Clarabel; the minimum must equal the
  structured branch-and-bound's cost.  This checks the dominance arguments (mu, rho, one side per
  block) rather than assuming them.
* gurobipy (full formulation, which fits the licence for N <= 6, and condensed at N = 15) on the
  states of a closed-loop run.
"""

import itertools

import numpy as np
import pytest

from aimpc_drake.cli.bench import record_instances
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import available_backends, extract, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from aimpc_drake.solvers.merge_instances import (
    FixedBinaryQp,
    enumerate_optimum,
    enumerated_min,
    random_state,
    rollout,
)
from tests.helpers import update1

_FixedBinaryQp = FixedBinaryQp  # the name tests/test_safety.py imports

SC = load_scenario("A")


@pytest.fixture(scope="module")
def instances():
    return record_instances("A", steps=12)


def _miqp(N, mode="joint", scenario=SC):
    sc = scenario.replace(ego_mpc={"N": N})
    return JointMiqp.from_scenario(sc, mode)


def _assignments(m, data, upd):
    """All binary assignments allowed by the rows that involve binaries only."""
    N, sl = m.N, m._slices
    lb, ub = data.xl[data.binary], data.xu[data.binary]
    pos = {j: i for i, j in enumerate(data.binary)}
    idx = {k: np.array([pos[j] for j in range(sl[k].start, sl[k].stop)]) for k in
           ("ul", "beta", "mu", "rho")}
    p = upd.ul_applied
    uls = [np.where(np.arange(N) >= j, 1 - p, p) for j in range(N + 1)]
    rhos = [(np.arange(N) >= r).astype(int) for r in range(N + 1)]
    for ul in uls:
        for mu in itertools.product((0, 1), repeat=N):
            mu = np.array(mu)
            for beta in itertools.product(*[(0, 1) if b else (0,) for b in mu]):
                for rho in rhos:
                    bits = np.zeros(data.binary.size)
                    bits[idx["ul"]], bits[idx["mu"]] = ul, mu
                    bits[idx["beta"]], bits[idx["rho"]] = beta, rho
                    if np.all(bits >= lb) and np.all(bits <= ub):
                        yield bits


@pytest.mark.parametrize("mode,which", [("joint", 0), ("joint", 6), ("joint", 9), ("cv", 6)])
def test_structured_matches_exhaustive_enumeration(instances, mode, which):
    m = _miqp(4, mode)
    upd = update1(m, **instances[which])
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    assert "structured" in res.detail
    data = extract(m.prog)
    best, count = enumerated_min(data, _assignments(m, data, upd))
    assert count > 100  # the enumeration is not vacuous
    if not np.isfinite(best):
        assert res.status == "infeasible"
        return
    assert res.status == "optimal" and res.mip_gap <= 1e-6
    assert res.get_optimal_cost() == pytest.approx(best, rel=1e-5, abs=1e-5)
    x = res.get_x_val()
    assert data.max_violation(x) <= 1e-6
    assert data.objective(x) == pytest.approx(res.get_optimal_cost(), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("N", [4, 5, 6])
def test_structured_matches_generic_bnb(instances, N):
    m = _miqp(N)
    compared = 0
    for inst in instances[::4]:
        upd = update1(m, **inst)
        r1 = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
        r2 = solve(m.prog, backend="bnb", node_limit=10**6)  # a node limit selects the generic
        assert "structured" in r1.detail and "structured" not in r2.detail
        if r2.status == "error":
            # The generic OSQP tree can fail to converge on this state-space form (a known
            # limit, docs/performance.md): a clear non-success status, never a wrong optimum.
            assert not r2.is_success()
            continue
        compared += 1
        assert r1.status == r2.status
        if r1.status == "optimal":
            assert r1.get_optimal_cost() == pytest.approx(r2.get_optimal_cost(), rel=1e-5,
                                                          abs=1e-5)
    assert compared >= len(instances[::4]) // 2


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy unusable")
@pytest.mark.parametrize("N", [5, 6, 15])
def test_structured_matches_gurobipy(instances, N):
    m = _miqp(N)
    for inst in instances[::2] if N == 15 else instances:
        upd = update1(m, **inst)
        r1 = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
        r2 = solve(m.prog, backend="gurobipy")
        assert r1.status == r2.status, (r1.detail, r2.detail)
        if r1.status == "optimal":
            c2 = r2.get_optimal_cost()
            assert r1.get_optimal_cost() == pytest.approx(c2, rel=1e-5, abs=1e-5)
            assert r1.mip_gap <= 1e-6


def test_structured_path_skips_extraction_but_checks_the_program(instances):
    m = _miqp(6)
    upd = update1(m, **instances[3])
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    x = res.get_x_val()
    assert m.prog.CheckSatisfied(m.prog.GetAllConstraints(), x, 1e-6)
    assert np.sum(m.prog.EvalBindings(m.prog.GetAllCosts(), x)) == pytest.approx(
        res.get_optimal_cost(), rel=1e-9)
    assert res.bound <= res.get_optimal_cost() + 1e-9


@pytest.mark.parametrize("N", [6, 15])
def test_qp_engines_agree(instances, N):
    """DAQP (default when installed) and OSQP under the structured tree: same statuses, same
    optima, both proven."""
    from aimpc_drake.solvers.merge_bnb import HAVE_DAQP

    if not HAVE_DAQP:
        pytest.skip("daqp not installed")
    m = _miqp(N)
    for inst in instances:
        upd = update1(m, **inst)
        out = {}
        for engine in ("osqp", "daqp"):
            out[engine] = solve(m.prog, backend="bnb",
                                structured=StructuredMergeBnb(m, engine).bound(upd))
        a, b = out["osqp"], out["daqp"]
        assert a.status == b.status
        if a.status == "optimal":
            assert b.get_optimal_cost() == pytest.approx(a.get_optimal_cost(), rel=1e-6, abs=1e-6)
            assert b.mip_gap <= 1e-6


# Two closed-loop MIQPs (scenario B, aiMPC) whose estimate has a weight of ~1e-13 where the true
# one is 0: with that coefficient gurobipy reports "optimal" with a cost 3 % and 19 % above
# bnb's (verified feasible) optimum.  JointMiqp.update zeroes such weights (ALPHA_SNAP); both
# solvers must agree.
TINY_ALPHA_CASES = [
    dict(N=10, t0=2.4, x_ego=[29.15664162659945, 13.912640224859214, 2.109511451767101, 0, 0],
         x_nv=[29.00000000000001, 10.0, 0.0], ul=0,
         alpha=[0.0, 2.756683770143365e-13, 0.9999999999997244], n0=5.0),
    dict(N=15, t0=1.6, x_ego=[18.304513014031564, 12.607553683754688, 1.272283798642086, 0, 0],
         x_nv=[20.277400000000014, 10.844, 0.0], ul=0,
         alpha=[1.089157763621449e-13, 0.0, 0.9999999999998911], n0=2.927),
]


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy unusable")
@pytest.mark.parametrize("case", TINY_ALPHA_CASES, ids=["N10", "N15"])
def test_tiny_imputed_weights_do_not_fool_gurobi(case):
    from aimpc_drake.formulations.joint_miqp import ALPHA_SNAP

    sc = load_scenario("B")
    sc = sc.replace(ego_mpc={"N": case["N"]})
    m = JointMiqp.from_scenario(sc, "joint")
    upd = update1(m, case["t0"], case["x_ego"], case["x_nv"], case["ul"],
                   np.array(case["alpha"]), 0.0, case["n0"])
    assert np.all((upd.alpha == 0) | (upd.alpha > ALPHA_SNAP))
    rb = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    rg = solve(m.prog, backend="gurobipy")
    assert rb.is_success() and rg.is_success()
    cb, cg = rb.get_optimal_cost(), rg.get_optimal_cost()
    assert abs(cb - cg) <= 1e-6 * max(1.0, abs(cg)), (cb, cg)


# ---------------------------------------------------------------- softened spacing (fallback)
def _soft_spacings(m, rng):
    """Per-step spacings in [L, L + gap]: the ego controller's soft-gap schedules, random ones
    and L all along (where a side flip between steps can no longer be excluded)."""
    L, d = m.vehicle.length_m, m.d_safe
    k = np.arange(1, m.N + 1)
    out = [L + (d - L) * np.minimum(1.0, th + (1 - th) * k / 4) for th in (0.75, 0.25, 0.0)]
    out.append(np.where(k <= 2, L + rng.uniform(0, d - L, m.N), d))
    out.append(np.full(m.N, L))
    return out


@pytest.mark.parametrize("which", [0, 5, 9])
def test_soft_spacing_matches_exhaustive_enumeration(instances, which):
    m = _miqp(4)
    rng = np.random.default_rng(which)
    checked = 0
    for spacing in _soft_spacings(m, rng):
        upd = update1(m, **instances[which], spacing_m=spacing)
        res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
        assert "structured" in res.detail
        data = extract(m.prog)
        qp = FixedBinaryQp(data)
        best = min(qp.cost(bits) for bits in _assignments(m, data, upd))
        checked += 1
        if not np.isfinite(best):
            assert res.status == "infeasible"
            continue
        assert res.status == "optimal"
        assert res.get_optimal_cost() == pytest.approx(best, rel=1e-5, abs=1e-5)
        assert data.max_violation(res.get_x_val()) <= 1e-6
    assert checked == 5


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy unusable")
def test_soft_spacing_matches_gurobipy(instances):
    m = _miqp(15)
    rng = np.random.default_rng(7)
    compared = 0
    for inst in instances[::3]:
        for spacing in _soft_spacings(m, rng):
            upd = update1(m, **inst, spacing_m=spacing)
            r1 = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
            r2 = solve(m.prog, backend="gurobipy")
            assert r1.status == r2.status, (r1.detail, r2.detail)
            if r1.status == "optimal":
                assert r1.get_optimal_cost() == pytest.approx(r2.get_optimal_cost(), rel=1e-5,
                                                              abs=1e-5)
                compared += 1
    assert compared >= 8


def test_spacing_is_validated_and_side_argument_checked(instances):
    m = _miqp(15)
    L = m.vehicle.length_m
    for bad in (np.full(15, L - 0.1), np.full(15, m.d_safe + 0.1), np.full(14, L),
                np.full(15, np.nan)):
        with pytest.raises(ValueError, match="spacing_m"):
            update1(m, **instances[0], spacing_m=bad)
    upd = update1(m, **instances[0])
    assert upd.blocks_ok  # default spacing: 2 (L + gap) > v_max dt
    # Spacing L all along: late in the horizon the reachable speeds differ by more than
    # 2 L / dt, so a side flip cannot be excluded: the structured search branches per step
    # there instead of declining.
    upd = update1(m, **instances[0], spacing_m=np.full(15, L))
    assert not upd.blocks_ok
    link = upd.side_link[0]
    assert link[0] and not link[-1]
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    assert "structured" in res.detail and res.status == "optimal" and res.mip_gap <= 1e-6


# ------------------------------------------------- short cars: side flips possible at small N
def _short_car_miqp(N, gap_m, mode="joint"):
    """Cars of length 1 m: 2 (L + gap) < v_rel dt early in the horizon, so the side of an
    in-lane run may flip between two steps, and small N already exercises per-step branching."""
    sc = SC.replace(vehicle={"length_m": 1.0}, ego_mpc={"N": N, "gap_m": gap_m})
    return JointMiqp.from_scenario(sc, mode)


# (mode, instance, NV offset [m], NV speed minus ego speed [m/s], gap [m]): NV beside the ego,
# chosen so that the relaxations cross the NV and the search branches (2 to 8 side branchings);
# the last two are infeasible.  (With the spacing required on both samples of every period the
# ego's body is in the NV's lane, an optimum cannot flip sides inside one in-lane run -- the NV
# passing through the ego between two samples; these cases come from a search over offsets and
# speeds.)
FLIP_CASES = [("joint", 6, -4.0, 4.0, 0.2), ("joint", 9, -4.0, 4.0, 0.2),
              ("joint", 6, 3.0, -2.0, 0.2), ("cv", 6, -4.0, 4.0, 0.2),
              ("joint", 9, -1.0, 2.0, 0.2), ("joint", 9, 0.0, 2.0, 0.2)]


@pytest.mark.parametrize("mode,which,off,dv,gap", FLIP_CASES)
def test_side_flips_match_exhaustive_enumeration(instances, mode, which, off, dv, gap):
    m = _short_car_miqp(4, gap, mode)
    inst = dict(instances[which])
    xe = inst["x_ego"]
    inst["x_nv"] = np.array([xe[0] + off, xe[1] + dv, 0.0])
    upd = update1(m, **inst)
    assert not upd.side_link.all()
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    assert "structured" in res.detail and " 0 side branchings" not in res.detail
    data = extract(m.prog)
    qp = FixedBinaryQp(data)
    best = min(qp.cost(bits) for bits in _assignments(m, data, upd))
    if not np.isfinite(best):
        assert res.status == "infeasible"
        return
    assert res.status == "optimal" and res.mip_gap <= 1e-6
    assert res.get_optimal_cost() == pytest.approx(best, rel=1e-5, abs=1e-5)
    assert data.max_violation(res.get_x_val()) <= 1e-6
    if (which, off) == (6, 3.0) and mode == "joint":
        plan = m.unpack(res.get_x_val(), 0.0)
        assert plan.mu.tolist() == [1, 1, 1, 1] and plan.beta[0].tolist() == [0, 0, 0, 0]


def test_structured_solver_is_used_only_when_handed_to_the_seam(instances):
    """No registry: the seam runs the structured search only when it is passed explicitly (and
    refuses one bound to another program); the update record is frozen and read-only."""
    import dataclasses

    m = _miqp(6)
    upd = update1(m, **instances[3])
    with_s = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    without = solve(m.prog, backend="bnb")
    assert "structured" in with_s.detail and "structured" not in without.detail
    assert with_s.status == without.status == "optimal"
    assert with_s.get_optimal_cost() == pytest.approx(without.get_optimal_cost(), rel=1e-6)
    other = _miqp(6)
    upd_other = update1(other, **instances[3])
    with pytest.raises(ValueError, match="another program"):
        solve(m.prog, backend="bnb", structured=StructuredMergeBnb(other).bound(upd_other))
    with pytest.raises(dataclasses.FrozenInstanceError):
        upd.x_ego = np.zeros(5)
    with pytest.raises(ValueError, match="read-only"):
        upd.x_ego[0] = 1.0
    # The record replays its own update: same program, same optimum.
    again = update1(m, **upd.inputs())
    np.testing.assert_array_equal(again.reach, upd.reach)
    assert solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(again)
                 ).get_optimal_cost() == pytest.approx(with_s.get_optimal_cost(), rel=1e-9)


# ----------------------------------------------------------------------
# K-NV joint MIQPs solved exactly: both branch-and-bounds against exhaustive enumeration.

def _knv_miqp(lanes, N=3, mode="joint", scenario=SC):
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
    m = _knv_miqp(lanes, mode=mode)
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
    m = _knv_miqp(lanes)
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
    m = _knv_miqp((1, 1), N=3, scenario=sc)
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
    m = _knv_miqp(lanes, N=N)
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
    m = _knv_miqp(lanes, N=N)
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
    m = _knv_miqp(lanes)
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


@pytest.mark.parametrize("mode", ["cv", "joint"])
def test_an_empty_slot_between_two_nvs_is_propagated_and_the_search_stays_exact(mode):
    """Two target-lane NVs closer than the ego's two spacings (a fixed prediction, or the
    reachable ranges, leave no room between them at some step): "behind the leader and ahead
    of the follower" is dropped there by propagation, and the optimum is the enumeration's."""
    m = _knv_miqp((1, 1), N=3, mode=mode)
    rng = np.random.default_rng(77)
    handler = StructuredMergeBnb(m)
    for dv in (0.0, 3.0):
        st = random_state(rng, m)
        s, v = float(st["x_ego"][0]), float(st["x_ego"][1])
        st["x_nv"] = np.array([[s + 3.0, v, 0.0], [s - 0.5 * m.d_safe - 3.0, v + dv, 0.0]])
        st["nv_s_ref0"] = st["x_nv"][:, 0] - m.nv_v_refs * st["t0"]
        if mode != "joint":
            st["alpha"] = None
        upd = m.update(**st)
        view = handler._view(upd)
        assert view["slots"] and np.any(view["slots"][0][2])   # the rule is in play
        groups, gid = [[(0, 3)], [(0, 3)]], np.zeros((2, 3), int)
        behind_leader = np.array([[0, 0, 0], [-1, -1, -1]])
        k = int(np.flatnonzero(view["slots"][0][2])[0])
        out = handler._propagate(behind_leader, groups, gid, view["order"], view["slots"])
        assert out is not None and out[1, k] == 0              # behind the follower too
        res = solve(m.prog, backend="bnb", structured=handler.bound(upd))
        _check_against_enumeration(m, st, res)
