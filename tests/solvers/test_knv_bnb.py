"""K-NV joint MIQPs solved exactly: branch-and-bound against exhaustive enumeration.

Small horizons (N = 3) keep the enumeration exhaustive: every binary assignment the program's
binary-only rows allow is fixed and its QP solved with Clarabel (tests/solvers/knv_gen.py).
"""

import numpy as np
import pytest

from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import extract, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from tests.solvers.knv_gen import enumerate_optimum, random_state

SC = load_scenario("A")


def _miqp(lanes, N=3, mode="joint"):
    sc = SC.replace(ego_mpc={"N": N})
    return JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [16.0] * len(lanes), mode,
                     nv_lanes=lanes)


def _check_against_enumeration(m, st, res):
    best, count = enumerate_optimum(m, st["ul_applied"])
    assert count > 50  # the enumeration is not vacuous
    if not np.isfinite(best):
        assert res.status == "infeasible", res.detail
        return False
    assert res.status == "optimal", res.detail
    assert res.get_optimal_cost() == pytest.approx(best, rel=1e-6, abs=1e-6)
    data = extract(m.prog)
    assert data.max_violation(res.get_x_val()) <= 1e-6
    return True


CASES = [((1, 1), "joint", 0), ((1, 1), "joint", 1), ((1, 1), "cv", 2),
         ((1, 1, 2), "joint", 3), ((1, 1, 2), "ca", 4), ((1, 2, 1, 2), "joint", 5)]


@pytest.mark.parametrize("lanes,mode,seed", CASES)
def test_generic_bnb_is_exact_on_k_nv_programs(lanes, mode, seed):
    m = _miqp(lanes, mode=mode)
    rng = np.random.default_rng(seed)
    feasible = 0
    for _ in range(2):
        st = random_state(rng, m)
        if mode != "joint":
            st["alpha"] = None
        upd = m.update(**st)
        handler = StructuredMergeBnb(m)
        res = solve(m.prog, backend="bnb", structured=handler.bound(upd))
        # Until the structured search covers K NVs it declines and the generic tree runs.
        assert ("structured" in res.detail) == handler.supported
        feasible += _check_against_enumeration(m, st, res)
    assert feasible >= 1  # not only infeasible instances


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_generic_bnb_is_exact_with_three_target_lane_nvs(seed):
    m = _miqp((1, 1, 1))
    rng = np.random.default_rng(100 + seed)
    st = random_state(rng, m)
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(m.update(**st)))
    _check_against_enumeration(m, st, res)
