"""Tests of the solver seam: extraction, backends, condensed formulation."""
import time

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from aimpc_drake.solvers import (BACKENDS, BackendUnavailableError, MiqpResult,  # noqa
                                 available_backends, condense, extract, solve, solve_data)

from aimpc_drake.solvers.random_miqp import random_miqp, build_prog, mpc_miqp

HAVE_GRB = "gurobipy" in available_backends()


def test_backend_names():
    assert set(BACKENDS) == {"bnb", "gurobipy", "scip", "drake-gurobi", "drake-mosek",
                             "drake-bnb"}
    av = available_backends()
    assert "bnb" in av and set(av) <= set(BACKENDS)
    assert available_backends() == av  # cached


def test_unavailable_backend_raises():
    d = random_miqp(0, nc=2, nb=2)
    prog, _ = build_prog(d)
    missing = [b for b in BACKENDS if b not in available_backends()]
    for b in missing:
        with pytest.raises(ValueError, match="available"):
            solve(prog, backend=b)
    with pytest.raises(ValueError):
        solve(prog, backend="nope")


def test_auto_backend():
    d = random_miqp(4, nc=3, nb=4)
    prog, _ = build_prog(d)
    r = solve(prog)
    ref = solve(prog, backend="bnb")
    assert isinstance(r, MiqpResult)
    assert r.backend in available_backends()
    assert abs(r.get_optimal_cost() - ref.get_optimal_cost()) <= 1e-5 * max(1, abs(ref.get_optimal_cost()))
    assert r.solve_time_s > 0


def test_extraction_matches_drake_and_is_fast():
    prog, v = mpc_miqp(0, N=30)
    data = extract(prog)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(prog.num_vars())
    cost = sum(prog.EvalBinding(b, x)[0] for b in prog.GetAllCosts())
    assert abs(data.objective(x) - cost) < 1e-8 * max(1, abs(cost))
    extract(prog)
    # Process CPU time, not wall time: on a shared machine other processes' load inflates
    # the wall time of this loop several fold.
    t = time.process_time()
    for _ in range(20):
        extract(prog)
    per = (time.process_time() - t) / 20
    assert per < 0.02  # target ~2-3 ms; generous for loaded CI machines


def test_condense_matches_full_via_bnb():
    d = random_miqp(7, nc=6, nb=5, n_ineq=5, n_eq=3)
    prog, x = build_prog(d)
    data = extract(prog)
    cd = condense(data)
    assert cd.eliminated.size == 3
    assert np.all(np.isin(data.binary, cd.keep))
    full = solve_data(data, "bnb")
    red = solve_data(cd.data, "bnb")
    assert full[2] == "optimal" and red[2] == "optimal"
    xr = cd.recover(red[0])
    assert data.max_violation(xr) <= 1e-6
    assert abs(data.objective(xr) - full[1]) <= 1e-5 * max(1, abs(full[1]))
    assert abs(red[1] - full[1]) <= 1e-5 * max(1, abs(full[1]))


@pytest.mark.skipif(not HAVE_GRB, reason="gurobipy unusable")
def test_gurobipy_condensed_equals_full():
    prog, v = mpc_miqp(1, N=12)
    rf = solve(prog, backend="gurobipy", condense=False)
    rc = solve(prog, backend="gurobipy", condense=True)
    assert "full formulation" in rf.detail and "condensed" in rc.detail
    assert rf.status == "optimal" and rc.status == "optimal"
    assert abs(rf.get_optimal_cost() - rc.get_optimal_cost()) <= 1e-5 * max(1, abs(rf.get_optimal_cost()))
    data = extract(prog)
    assert data.max_violation(rc.get_x_val()) <= 1e-5


@pytest.mark.skipif(not HAVE_GRB, reason="gurobipy unusable")
def test_gurobipy_large_mpc_uses_condensed():
    prog, v = mpc_miqp(0, N=30)  # 214 variables > 200 (pip licence)
    r = solve(prog, backend="gurobipy", time_limit_s=20)
    assert r.status == "optimal"
    assert r.GetSolution(v["X"]).shape == (31, 4)
    data = extract(prog)
    assert data.max_violation(r.get_x_val()) <= 1e-5


@pytest.mark.skipif("scip" not in available_backends(), reason="pyscipopt unusable")
def test_scip_small():
    d = random_miqp(2, nc=3, nb=5)
    prog, _ = build_prog(d)
    r = solve(prog, backend="scip")
    ref = solve(prog, backend="bnb")
    assert r.status == "optimal"
    assert abs(r.get_optimal_cost() - ref.get_optimal_cost()) <= 1e-5 * max(1, abs(ref.get_optimal_cost()))


@pytest.mark.skipif("drake-bnb" not in available_backends(), reason="no Clarabel")
def test_drake_bnb_reference():
    d = random_miqp(5, nc=3, nb=3)
    prog, _ = build_prog(d)
    r = solve(prog, backend="drake-bnb")
    ref = solve(prog, backend="bnb")
    assert r.backend == "drake-bnb"
    if r.status == "optimal":
        assert abs(r.get_optimal_cost() - ref.get_optimal_cost()) <= 1e-4 * max(1, abs(ref.get_optimal_cost()))
    else:
        assert r.status == "error"


@pytest.mark.skipif(not HAVE_GRB, reason="gurobipy unusable")
def test_gurobipy_infeasible_and_time_limit():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    b = prog.NewBinaryVariables(1)
    prog.AddQuadraticCost(x[0] ** 2 + x[1] ** 2)
    prog.AddLinearConstraint(x[0] + x[1] >= 5 + b[0])
    prog.AddLinearConstraint(x[0] + x[1] <= 4)
    r = solve(prog, backend="gurobipy")
    assert r.status == "infeasible" and not r.is_success()


def test_backends_are_objects_behind_one_interface():
    """One Backend object per name; each returns a BackendOutput for a SolveRequest, and the
    seam's MiqpResult is made from it (same point and cost as calling the object)."""
    from aimpc_drake.solvers import BACKEND_OBJECTS, Backend, BackendOutput, SolveRequest

    assert tuple(BACKEND_OBJECTS) == BACKENDS
    assert all(isinstance(b, Backend) and b.name == n for n, b in BACKEND_OBJECTS.items())
    d = random_miqp(4, nc=3, nb=4)
    prog, _ = build_prog(d)
    data = extract(prog)
    usable = [n for n in ("bnb", "scip", "gurobipy") if n in available_backends()]
    assert "bnb" in usable
    for name in usable:
        req = SolveRequest(prog, data, None, None, None, None, None, None)
        out = BACKEND_OBJECTS[name].solve(req)
        assert isinstance(out, BackendOutput) and out.status == "optimal"
        res = solve(prog, backend=name)
        assert isinstance(res, MiqpResult) and res.backend == name
        assert res.get_optimal_cost() == pytest.approx(data.objective(out.x), rel=1e-5, abs=1e-6)


@pytest.mark.skipif("drake-bnb" not in available_backends(), reason="no Clarabel")
def test_drake_bnb_optimum_carries_drakes_stopping_gap():
    """Drake's MixedIntegerBranchAndBound stops at a gap of 1e-2 (absolute or relative): its
    "optimal" is not proven to REL_GAP, and the result's gap and bound say so."""
    from aimpc_drake.solvers.bnb import REL_GAP

    d = random_miqp(5, nc=3, nb=3)
    prog, _ = build_prog(d)
    r = solve(prog, backend="drake-bnb")
    ref = solve(prog, backend="bnb")
    assert r.status == "optimal" and ref.status == "optimal"
    assert r.mip_gap > 100 * REL_GAP and ref.mip_gap <= REL_GAP
    assert r.bound <= ref.get_optimal_cost() <= r.get_optimal_cost() + 1e-6
    assert "1e-2" in r.detail


@pytest.mark.skipif("drake-bnb" not in available_backends(), reason="no Clarabel")
def test_optimum_after_the_time_limit_is_not_reported_as_optimal():
    """drake-bnb cannot stop at a time limit: a point it proves after the limit is the
    limit's incumbent (same point), flagged over the limit, and the detail says by how much."""
    d = random_miqp(5, nc=3, nb=3)
    prog, _ = build_prog(d)
    free = solve(prog, backend="drake-bnb")
    late = solve(prog, backend="drake-bnb", time_limit_s=1e-6)
    assert free.status == "optimal" and not free.over_time_limit
    assert late.status == "time_limit_incumbent" and late.is_success() and late.over_time_limit
    assert late.solve_time_s > late.time_limit_s == 1e-6
    assert "over the time limit" in late.detail
    np.testing.assert_allclose(late.get_x_val(), free.get_x_val(), atol=1e-6)
    within = solve(prog, backend="bnb", time_limit_s=60.0)
    assert within.status == "optimal" and not within.over_time_limit


@pytest.mark.skipif("drake-bnb" not in available_backends(), reason="no Clarabel")
def test_controller_step_over_the_time_limit_is_recorded_as_such():
    """One closed-loop step with drake-bnb and a limit it cannot keep: the step record says
    time_limit_incumbent (not optimal) and why."""
    from aimpc_drake.diagram import build_closed_loop
    from aimpc_drake.params import load_scenario
    from aimpc_drake.simulate import make_simulator

    sc = load_scenario("A").replace(ego_mpc={"N": 4})
    loop = build_closed_loop(sc, "nonadaptive", "drake-bnb", time_limit_s=1e-3)
    sim = make_simulator(loop.diagram, sc)
    sim.Initialize()
    sim.AdvanceTo(0.5 * sc.dt_s)
    recs = loop.step_records(sim.get_context())
    assert recs and recs[0].backend == "drake-bnb"
    assert recs[0].status == "time_limit_incumbent"
    assert "over the time limit" in recs[0].detail


def test_structured_path_reads_the_programs_bindings_once():
    """``structure_once``: the structure is read at the first call and kept while the number of
    variables stays (coefficient updates need nothing); a new variable re-reads it; a program
    with an unsupported constraint is refused at the first call."""
    from aimpc_drake.solvers.extract import structure_once

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    c = prog.AddLinearConstraint(np.array([[1.0, 1.0]]), [0.0], [1.0], x)
    prog.AddQuadraticCost(np.eye(2), np.zeros(2), x)
    s = structure_once(prog)
    assert s.n == 2 and structure_once(prog) is s
    c.evaluator().set_bounds([0.5], [2.0])
    assert structure_once(prog) is s
    prog.NewContinuousVariables(1, "y")
    s2 = structure_once(prog)
    assert s2 is not s and s2.n == 3
    bad = MathematicalProgram()
    z = bad.NewContinuousVariables(2, "z")
    bad.AddConstraint(z[0] * z[1] >= 1.0)
    with pytest.raises(ValueError, match="unsupported"):
        structure_once(bad)


def test_program_checker_is_the_programs_own_check_and_cost():
    """``program_checker``: feasibility is ``CheckSatisfied`` over every constraint and the
    cost is ``EvalBindings``' sum to the last digit, also after the coefficients change."""
    from aimpc_drake.solvers.extract import program_checker

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3, "x")
    c = prog.AddLinearConstraint(np.array([[1.0, 1.0, 0.0]]), [0.0], [1.0], x)
    q = prog.AddQuadraticCost(np.diag([2.0, 1.0, 3.0]), np.array([0.1, -0.2, 0.3]), 0.7, x)
    prog.AddLinearCost(np.array([1.5]), 0.25, x[2:])
    feasible, objective = program_checker(prog, 1e-6)
    rng = np.random.default_rng(3)
    for _ in range(20):
        v = rng.uniform(-1, 1, 3)
        want = float(np.sum(prog.EvalBindings(prog.GetAllCosts(), v)))
        assert objective(v) == want
        assert feasible(v) == bool(prog.CheckSatisfied(prog.GetAllConstraints(), v, 1e-6))
    q.evaluator().UpdateCoefficients(np.eye(3), np.ones(3), -1.0, is_convex=True)
    c.evaluator().set_bounds([5.0], [6.0])
    v = np.array([0.2, 0.3, 0.4])
    assert objective(v) == float(np.sum(prog.EvalBindings(prog.GetAllCosts(), v)))
    assert not feasible(v)
