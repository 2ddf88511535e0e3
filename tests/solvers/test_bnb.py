"""Tests of the OSQP branch-and-bound backend (``backend="bnb"``)."""
import itertools
import time

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolutionResult

from aimpc_drake.solvers import solve, available_backends, extract

from aimpc_drake.solvers.random_miqp import random_miqp, build_prog


def _violation(d, x):
    A, b, E, e = d["A"], d["b"], d["E"], d["e"]
    nc = d["nc"]
    v = max(0.0, float(np.max(A @ x - b)))
    if len(e):
        v = max(v, float(np.max(np.abs(E @ x - e))))
    v = max(v, float(np.max(np.maximum(x[:nc] - d["xu"], d["xl"] - x[:nc]))))
    xb = x[nc:]
    v = max(v, float(np.max(np.abs(xb - np.round(xb)))), float(np.max(-xb)), float(np.max(xb - 1)))
    return v


def _enumerate(d):
    best = np.inf
    for bits in itertools.product([0.0, 1.0], repeat=d["nb"]):
        p2, _ = build_prog(d, fixed=np.array(bits))
        r = ClarabelSolver().Solve(p2)
        if r.is_success():
            best = min(best, r.get_optimal_cost())
    return best


@pytest.mark.parametrize("seed", range(10))
def test_bnb_matches_enumeration(seed):
    nb = 4 + seed % 5
    d = random_miqp(seed, nc=3 + seed % 3, nb=nb, n_ineq=5, n_eq=1 + seed % 2)
    prog, x = build_prog(d)
    res = solve(prog, backend="bnb")
    ref = _enumerate(d)
    assert res.backend == "bnb"
    assert res.status == "optimal" and res.is_success()
    assert res.get_solution_result() == SolutionResult.kSolutionFound
    assert abs(res.get_optimal_cost() - ref) <= 1e-5 * max(1.0, abs(ref))
    xv = res.GetSolution(x)
    assert _violation(d, xv) <= 1e-6
    assert res.mip_gap <= 1e-6
    assert res.nodes >= 1


def _cmp_instance(seed):
    d = random_miqp(100 + seed, nc=12, nb=30, n_ineq=4, n_eq=1)
    return d, build_prog(d)


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy unusable")
@pytest.mark.parametrize("seed", range(3))
def test_bnb_vs_gurobipy(seed):
    d, (prog, x) = _cmp_instance(seed)
    r1 = solve(prog, backend="bnb", time_limit_s=20)
    r2 = solve(prog, backend="gurobipy", time_limit_s=20)
    assert r1.status == "optimal" and r2.status == "optimal"
    assert abs(r1.get_optimal_cost() - r2.get_optimal_cost()) <= 1e-5 * max(1, abs(r2.get_optimal_cost()))
    assert _violation(d, r1.GetSolution(x)) <= 1e-6


@pytest.mark.skipif("scip" not in available_backends(), reason="pyscipopt unusable")
def test_bnb_vs_scip():
    d, (prog, x) = _cmp_instance(1)
    r1 = solve(prog, backend="bnb", time_limit_s=20)
    r2 = solve(prog, backend="scip", time_limit_s=20)
    assert r1.status == "optimal" and r2.status == "optimal"
    assert abs(r1.get_optimal_cost() - r2.get_optimal_cost()) <= 1e-5 * max(1, abs(r2.get_optimal_cost()))


def test_infeasible():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    b = prog.NewBinaryVariables(2)
    prog.AddQuadraticCost(x[0] ** 2 + x[1] ** 2)
    prog.AddLinearConstraint(x[0] + x[1] >= 5 + 10 * b[0])
    prog.AddLinearConstraint(x[0] + x[1] <= 4 - b[1])
    res = solve(prog, backend="bnb")
    assert not res.is_success()
    assert res.status == "infeasible"
    assert res.get_solution_result() == SolutionResult.kInfeasibleConstraints
    assert res.get_optimal_cost() == np.inf


def test_infeasible_only_integer():
    # relaxation feasible (b = 0.5) but no binary assignment is
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1)
    b = prog.NewBinaryVariables(1)
    prog.AddQuadraticCost(x[0] ** 2)
    prog.AddLinearEqualityConstraint(2 * b[0] == 1 + 0 * x[0])
    res = solve(prog, backend="bnb")
    assert res.status == "infeasible" and not res.is_success()


def test_no_binaries_plain_qp():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3)
    prog.AddQuadraticCost(np.diag([2.0, 4.0, 1.0]), np.array([-2.0, 0.0, 1.0]), 3.0, x)
    prog.AddLinearConstraint(x[0] + x[1] + x[2] == 1.0)
    res = solve(prog, backend="bnb")
    ref = ClarabelSolver().Solve(prog)
    assert res.status == "optimal"
    assert res.nodes == 1
    assert abs(res.get_optimal_cost() - ref.get_optimal_cost()) < 1e-6
    np.testing.assert_allclose(res.GetSolution(x), ref.GetSolution(x), atol=1e-5)


def test_all_binaries_fixed_by_bounds():
    d = random_miqp(3, nc=3, nb=4)
    prog, x = build_prog(d)
    fix = np.round(d["x0"][3:])
    prog.AddBoundingBoxConstraint(fix, fix, x[3:])
    res = solve(prog, backend="bnb")
    p2, _ = build_prog(d, fixed=fix)
    ref = ClarabelSolver().Solve(p2)
    assert res.status == "optimal"
    np.testing.assert_array_equal(res.GetSolution(x[3:]), fix)
    assert abs(res.get_optimal_cost() - ref.get_optimal_cost()) <= 1e-5 * max(1, abs(ref.get_optimal_cost()))


def test_unsupported_raise():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.NewBinaryVariables(1)
    prog.AddCost(x[0] ** 4)
    with pytest.raises(ValueError, match="unsupported"):
        solve(prog, backend="bnb")
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddQuadraticCost(x[0] * x[0] - x[1] * x[1])
    with pytest.raises(ValueError, match="not convex"):
        solve(prog, backend="bnb")
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3)
    prog.AddLorentzConeConstraint(x)
    with pytest.raises(ValueError, match="Lorentz"):
        solve(prog, backend="bnb")
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddConstraint(x[0] * x[1] <= 1)
    with pytest.raises(ValueError):
        solve(prog, backend="bnb")


def _hard_instance():
    d = random_miqp(1, nc=20, nb=30, n_ineq=40, n_eq=3)  # many OSQP-hard nodes
    return d, build_prog(d)


def test_time_limit_honoured():
    d, (prog, x) = _hard_instance()
    t = time.perf_counter()
    res = solve(prog, backend="bnb", time_limit_s=0.05)
    el = time.perf_counter() - t
    assert el < 0.5
    assert res.status in ("optimal", "time_limit_incumbent", "time_limit_no_incumbent")
    if res.status == "time_limit_no_incumbent":
        assert not res.is_success()
        assert res.get_solution_result() == SolutionResult.kIterationLimit
    if res.is_success():
        assert _violation(d, res.GetSolution(x)) <= 1e-6


def test_node_limit():
    d, (prog, x) = _cmp_instance(0)
    res = solve(prog, backend="bnb", node_limit=3)
    assert res.status in ("node_limit_incumbent", "node_limit_no_incumbent")
    assert res.nodes <= 5
    assert res.get_solution_result() == SolutionResult.kIterationLimit


def test_initial_guess_used_and_bad_guess_harmless():
    d, (prog, x) = _cmp_instance(2)
    r0 = solve(prog, backend="bnb")
    r1 = solve(prog, backend="bnb", initial_guess=r0.get_x_val())
    assert r1.status == "optimal"
    assert r1.nodes <= r0.nodes
    assert "initial guess accepted" in r1.detail
    assert abs(r1.get_optimal_cost() - r0.get_optimal_cost()) <= 1e-6 * max(1, abs(r0.get_optimal_cost()))
    bad = np.full(prog.num_vars(), 1e3)
    r2 = solve(prog, backend="bnb", initial_guess=bad)
    assert r2.status == "optimal"
    assert abs(r2.get_optimal_cost() - r0.get_optimal_cost()) <= 1e-6 * max(1, abs(r0.get_optimal_cost()))
    with pytest.raises(ValueError):
        solve(prog, backend="bnb", initial_guess=np.zeros(3))


def test_branch_priority_same_optimum():
    d, (prog, x) = _cmp_instance(0)
    r0 = solve(prog, backend="bnb")
    prio = np.arange(prog.num_vars())
    r1 = solve(prog, backend="bnb", branch_priority=prio)
    assert r1.status == "optimal"
    assert abs(r1.get_optimal_cost() - r0.get_optimal_cost()) <= 1e-6 * max(1, abs(r0.get_optimal_cost()))


def test_getsolution_shapes_and_ordering():
    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(2, 3, "X")
    b = prog.NewBinaryVariables(2, "b")
    y = prog.NewContinuousVariables(1, "y")
    target = np.arange(6.0).reshape(2, 3)
    prog.AddQuadraticErrorCost(np.eye(6), target.reshape(-1), X.reshape(-1))
    prog.AddQuadraticCost((y[0] - 7.0) ** 2)
    prog.AddLinearCost(-b[0] + b[1])
    res = solve(prog, backend="bnb")
    assert res.status == "optimal"
    assert res.GetSolution(X).shape == (2, 3)
    np.testing.assert_allclose(res.GetSolution(X), target, atol=1e-5)
    assert isinstance(res.GetSolution(y[0]), float)
    np.testing.assert_allclose(res.GetSolution(b), [1.0, 0.0])
    xv = res.get_x_val()
    dv = prog.decision_variables()
    assert xv.shape == (prog.num_vars(),)
    for i, v in enumerate(dv):
        assert xv[i] == res.GetSolution(v)
    e = res.GetSolution(np.array([X[0, 1] + 2 * y[0], b[0] * 3]))
    np.testing.assert_allclose(e, [1.0 + 14.0, 3.0], atol=1e-5)
    assert abs(res.get_optimal_cost() - (-1.0)) < 1e-6  # constant terms included (49 - 49)


def test_repeated_solve_with_updated_coefficients():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    b = prog.NewBinaryVariables(1)
    cost = prog.AddQuadraticCost(np.eye(2), np.zeros(2), x)
    con = prog.AddLinearConstraint(np.array([[1.0, 0.0, -5.0]]), [-np.inf], [1.0],
                                   np.concatenate([x, b]))
    prog.AddLinearCost(0.5 * b[0])
    for k, tgt in enumerate([0.0, 3.0, 4.0]):
        cost.evaluator().UpdateCoefficients(np.eye(2), -np.array([tgt, 0.0]))
        con.evaluator().UpdateUpperBound([1.0 + 0.1 * k])
        res = solve(prog, backend="bnb")
        best = min(0.5 * (min(tgt, 1.0 + 0.1 * k) - tgt) ** 2,
                   0.5 * (min(tgt, 6.0 + 0.1 * k) - tgt) ** 2 + 0.5) - 0.5 * tgt ** 2
        assert abs(res.get_optimal_cost() - best) < 1e-6, (k, res.get_optimal_cost(), best)


# ------------------------------------------------------------ node-QP engines of the generic tree
@pytest.mark.parametrize("seed", range(6))
def test_daqp_and_osqp_engines_agree_with_enumeration(seed):
    """The default engine (DAQP on the condensed program) and the OSQP engine on the full one:
    same status, same optimum as enumeration, both proven."""
    from aimpc_drake.solvers.bnb import solve_bnb_data
    from aimpc_drake.solvers.daqp_qp import HAVE_DAQP

    if not HAVE_DAQP:
        pytest.skip("daqp not installed")
    d = random_miqp(300 + seed, nc=3 + seed % 3, nb=4 + seed % 4, n_ineq=5, n_eq=1 + seed % 2)
    prog, x = build_prog(d)
    data = extract(prog)
    ref = _enumerate(d)
    for engine in ("daqp", "osqp"):
        o = solve_bnb_data(data, engine=engine)
        assert o.status == "optimal" and o.mip_gap <= 1e-6, (engine, o.detail)
        assert abs(o.cost - ref) <= 1e-5 * max(1.0, abs(ref)), engine
        assert data.max_violation(o.x) <= 1e-6
        assert ("DAQP" in o.detail) == (engine == "daqp")


def test_engine_argument_checked():
    from aimpc_drake.solvers.bnb import solve_bnb_data

    d = random_miqp(1, nc=2, nb=2, n_ineq=2, n_eq=0)
    with pytest.raises(ValueError, match="engine"):
        solve_bnb_data(extract(build_prog(d)[0]), engine="cplex")


@pytest.mark.skipif("gurobipy" not in available_backends(), reason="gurobipy unusable")
def test_thirty_binaries_proven_and_equal_to_gurobipy():
    """Programs with 30 binaries that the OSQP tree did not prove within 20 s (the hard random
    MIQP; the MPC-like program with 30 big-M binaries and dynamics equalities): the default
    generic tree proves them, with gurobipy's optimum.  (Their times: analysis/generic_bnb.py.)"""
    from aimpc_drake.solvers.random_miqp import mpc_miqp

    for prog in (_hard_instance()[1][0], mpc_miqp(0, N=30)[0]):
        r1 = solve(prog, backend="bnb", time_limit_s=60)
        r2 = solve(prog, backend="gurobipy", time_limit_s=60)
        assert r1.status == "optimal" and r1.mip_gap <= 1e-6, r1.detail
        assert r2.status == "optimal"
        c2 = r2.get_optimal_cost()
        assert abs(r1.get_optimal_cost() - c2) <= 1e-5 * max(1.0, abs(c2))
        assert extract(prog).max_violation(r1.get_x_val()) <= 1e-6
