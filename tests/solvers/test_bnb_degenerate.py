"""``bnb`` on degenerate programs: a correct answer or a clear status, always within its limits.

Every solve runs with ``time_limit_s`` and ``node_limit`` and must return within the limit plus
``SLACK_S``.  References: exhaustive enumeration of the binaries with the fixed binaries folded
into the row bounds and the continuous QP solved by Clarabel (exact even under a huge big-M), and
gurobipy where it imports (not on huge big-M: its integrality tolerance accepts b = 5e-8 as 0 and
returns a point violating ``x <= 1e8 b`` by 5, so it is no reference there).

Not covered here because Drake aborts the process (DRAKE_DEMAND) before any solve: NaN in a
constraint matrix or in constraint / bounding-box bounds given at construction time.  NaN that
Drake accepts (cost vectors and constants, ``set_bounds``, a NaN Hessian, data passed directly as
``MiqpData``) must give ``ValueError``.
Behaviour pinned here (see ``aimpc_drake/solvers/bnb.py``):

* relaxation unbounded -> ``unbounded`` (also when no binary assignment is feasible: the status
  then reads "unbounded if feasible", as Gurobi's INF_OR_UNBD);
* node limit: the initial guess, the root and its rounding run before the limit is checked and a
  node may add its fixed-binary QP, so ``nodes <= max(node_limit + 1, 3)``;
* huge big-M: ``optimal`` only within ``max(1e-5, mip_gap)`` of the enumerated optimum with
  ``mip_gap <= 1e-3``; otherwise ``error`` (no point), never ``infeasible`` for a feasible program.
"""
import itertools
import time

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram


from aimpc_drake.solvers import available_backends, extract, solve, solve_data

from aimpc_drake.solvers.random_miqp import random_miqp, build_prog

TL = 5.0          # time limit of every solve [s]
NL = 2000         # node limit of every solve
SLACK_S = 2.0     # allowed overshoot of the wall time (extraction, OSQP setup, a last node QP)
HAS_GUROBI = "gurobipy" in available_backends()


def _solve(prog, backend="bnb", tl=TL, nl=NL, **kw):
    t = time.perf_counter()
    res = solve(prog, backend=backend, time_limit_s=tl, node_limit=nl, **kw)
    el = time.perf_counter() - t
    # The limit must be honoured; without one there is nothing to honour (an unlimited proof's
    # wall time only measures the machine's load).
    if tl is not None:
        assert el < tl + SLACK_S, (el, res.status, res.detail)
    return res


def _reference(prog):
    """Exact optimum by enumeration: (cost, feasible); cost inf if no assignment is feasible."""
    d = extract(prog)
    n, B = d.n, d.binary
    C = np.setdiff1d(np.arange(n), B)
    P, A = d.P.toarray(), d.A.toarray()
    best = np.inf
    for bits in itertools.product((0.0, 1.0), repeat=B.size):
        xb = np.array(bits)
        if np.any(xb < d.xl[B] - 1e-9) or np.any(xb > d.xu[B] + 1e-9):
            continue
        shift = A[:, B] @ xb
        l, u = d.l - shift, d.u - shift
        Ac = A[:, C]
        rowc = np.any(Ac != 0, axis=1)
        if np.any((l[~rowc] > 1e-9) | (u[~rowc] < -1e-9)):
            continue
        const = d.c + 0.5 * xb @ P[np.ix_(B, B)] @ xb + d.q[B] @ xb
        if C.size == 0:
            best = min(best, const)
            continue
        p = MathematicalProgram()
        x = p.NewContinuousVariables(C.size)
        p.AddQuadraticCost(P[np.ix_(C, C)], d.q[C] + P[np.ix_(C, B)] @ xb, const, x,
                           is_convex=True)
        if rowc.any():
            p.AddLinearConstraint(Ac[rowc], l[rowc], u[rowc], x)
        p.AddBoundingBoxConstraint(d.xl[C], d.xu[C], x)
        r = ClarabelSolver().Solve(p)
        if r.is_success():
            best = min(best, r.get_optimal_cost())
    return best


def _assert_matches(res, prog, ref, tol=1e-5):
    if np.isinf(ref):
        assert res.status == "infeasible" and not res.is_success(), (res.status, res.detail)
        return
    assert res.status == "optimal", (res.status, res.detail)
    assert abs(res.get_optimal_cost() - ref) <= tol * max(1.0, abs(ref)), \
        (res.get_optimal_cost(), ref, res.detail)
    assert extract(prog).max_violation(res.get_x_val()) <= 1e-6


# ----------------------------------------------------------------------------- programs
def lp_box():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    p.AddLinearCost(x[0] - 2 * x[1] + 1.0)
    p.AddBoundingBoxConstraint(-1, 1, x)
    return p


def lp_rows():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    p.AddLinearCost(-x[0] - x[1])
    p.AddLinearConstraint(x[0] + 2 * x[1] <= 4)
    p.AddLinearConstraint(3 * x[0] + x[1] <= 6)
    p.AddBoundingBoxConstraint(0, np.inf, x)
    return p


def qp_inequalities():
    d = random_miqp(11, nc=5, nb=3, n_ineq=6, n_eq=0)
    return build_prog(d, binaries=False)[0]


def fixed_by_fractional_bounds():
    # binary bounds [0.5, 1] and [0, 0.4] fix b0 = 1, b1 = 0
    d = random_miqp(12, nc=3, nb=3)
    p, x = build_prog(d)
    p.AddBoundingBoxConstraint(0.5, 1.0, x[3])
    p.AddBoundingBoxConstraint(0.0, 0.4, x[4])
    p.AddBoundingBoxConstraint(1.0, 1.0, x[5])
    return p


def fixed_by_equalities():
    d = random_miqp(3, nc=3, nb=4)
    p, x = build_prog(d)
    p.AddLinearEqualityConstraint(np.eye(4), np.round(d["x0"][3:]), x[3:])
    return p


def fixed_by_equality_sum():
    # b0 + b1 + b2 = 3 fixes all three through one row
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    b = p.NewBinaryVariables(3)
    p.AddQuadraticCost((x[0] - 1) ** 2 + (x[1] + b[0] - 2 * b[2]) ** 2)
    p.AddLinearEqualityConstraint(b[0] + b[1] + b[2] == 3)
    p.AddLinearConstraint(x[0] + x[1] <= 0.5 + b[1])
    return p


def equality_only_feasible():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    b = p.NewBinaryVariables(2)
    p.AddQuadraticCost(x[0] ** 2 + x[1] ** 2)
    p.AddLinearEqualityConstraint(x[0] + x[1] + b[0] + b[1] == 3)
    p.AddLinearEqualityConstraint(x[0] - x[1] == 0.5 * b[0])
    return p


def equality_only_duplicated_rank_deficient():
    p = equality_only_feasible()
    x = p.decision_variables()
    for _ in range(2):
        p.AddLinearEqualityConstraint(x[0] - x[1] - 0.5 * x[2] == 0)
        p.AddLinearEqualityConstraint(2 * x[0] - 2 * x[1] - x[2] == 0)  # a multiple
    return p


def equality_only_infeasible_continuous():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    b = p.NewBinaryVariables(1)
    p.AddQuadraticCost(x[0] ** 2 + b[0])
    p.AddLinearEqualityConstraint(x[0] + x[1] + b[0] == 1)
    p.AddLinearEqualityConstraint(x[0] + x[1] + b[0] == 2)
    return p


def equality_only_infeasible_integer():
    # relaxation feasible (b = 0.5 each), no 0/1 assignment
    p = MathematicalProgram()
    x = p.NewContinuousVariables(1)
    b = p.NewBinaryVariables(3)
    p.AddQuadraticCost(x[0] ** 2 + b[0])
    p.AddLinearEqualityConstraint(b[0] + b[1] + b[2] == 1.5)
    p.AddLinearEqualityConstraint(x[0] - b[0] == 0)
    return p


def _dup(k):
    def build():
        d = random_miqp(4, nc=3, nb=4)
        p, x = build_prog(d)
        for _ in range(k - 1):
            p.AddLinearConstraint(d["A"], np.full(len(d["b"]), -np.inf), d["b"], x)
            p.AddLinearEqualityConstraint(d["E"], d["e"], x)
            p.AddBoundingBoxConstraint(0, 1, x[3:])          # the same binary bound again
            p.AddBoundingBoxConstraint(d["xl"], d["xu"], x[:3])
        return p
    build.__name__ = f"duplicate_rows_x{k}"
    return build


def only_binaries_quadratic():
    p = MathematicalProgram()
    b = p.NewBinaryVariables(4)
    Q = np.array([[2.0, 0.5, 0, 0], [0.5, 1.0, 0.2, 0], [0, 0.2, 3.0, -1], [0, 0, -1, 2.0]])
    p.AddQuadraticCost(Q, np.array([-1.5, -0.4, -2.0, 0.3]), 0.7, b, is_convex=True)
    p.AddLinearConstraint(b[0] + b[2] <= 1)
    return p


def only_binaries_no_cost():
    p = MathematicalProgram()
    b = p.NewBinaryVariables(3)
    p.AddLinearConstraint(b[0] + b[1] >= 1)
    return p


def empty_program():
    return MathematicalProgram()


def empty_program_constant_cost():
    p = MathematicalProgram()
    p.AddLinearCost(np.zeros(0), 3.0, np.array([], dtype=object))
    return p


REFERENCE_CASES = [lp_box, lp_rows, qp_inequalities, fixed_by_fractional_bounds,
                   fixed_by_equalities, fixed_by_equality_sum, equality_only_feasible,
                   equality_only_duplicated_rank_deficient, equality_only_infeasible_continuous,
                   equality_only_infeasible_integer, _dup(2), _dup(3), only_binaries_quadratic,
                   only_binaries_no_cost, empty_program, empty_program_constant_cost]


@pytest.mark.parametrize("build", REFERENCE_CASES, ids=lambda f: f.__name__)
def test_degenerate_matches_enumeration(build):
    prog = build()
    res = _solve(prog)
    _assert_matches(res, prog, _reference(prog))
    if HAS_GUROBI and prog.num_vars():
        g = _solve(prog, backend="gurobipy")
        assert g.status == res.status
        if res.status == "optimal":
            assert abs(g.get_optimal_cost() - res.get_optimal_cost()) <= \
                1e-5 * max(1.0, abs(res.get_optimal_cost()))


def test_empty_program_result_shapes():
    res = _solve(empty_program_constant_cost())
    assert res.status == "optimal" and res.get_optimal_cost() == 3.0
    assert res.get_x_val().shape == (0,)


def test_duplicates_do_not_change_the_optimum():
    costs = [_solve(_dup(k)()).get_optimal_cost() for k in (1, 2, 3)]
    assert max(costs) - min(costs) <= 1e-5 * max(1.0, abs(costs[0]))


# ----------------------------------------------------------------------------- unbounded
def unbounded_lp_free_variable():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    p.AddLinearCost(x[0])
    p.AddBoundingBoxConstraint(-1, 1, x[1])
    return p


def unbounded_with_binaries():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    b = p.NewBinaryVariables(2)
    p.AddLinearCost(x[0] + b[0])
    p.AddQuadraticCost(x[1] ** 2)
    p.AddLinearConstraint(x[1] >= b[1])
    return p


def unbounded_singular_hessian():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    b = p.NewBinaryVariables(1)
    p.AddQuadraticCost((x[0] - x[1]) ** 2 + x[0] + b[0])
    return p


@pytest.mark.parametrize("build", [unbounded_lp_free_variable, unbounded_with_binaries,
                                   unbounded_singular_hessian], ids=lambda f: f.__name__)
def test_unbounded_relaxation(build):
    res = _solve(build())
    assert res.status == "unbounded", (res.status, res.detail)
    assert not res.is_success() and res.get_optimal_cost() == -np.inf


def test_unbounded_relaxation_without_feasible_assignment_is_not_success():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(1)
    b = p.NewBinaryVariables(1)
    p.AddLinearCost(x[0])
    p.AddLinearEqualityConstraint(2 * b[0] == 1)
    res = _solve(p)
    assert res.status in ("unbounded", "infeasible") and not res.is_success()


# ----------------------------------------------------------------------------- big-M
def _bigm_pair(M, fixed=None):
    """x0 <= 1 + M b0, -x1 <= 0.5 + M b1, targets (3, -2): optimum 3 with b = (1, 1)."""
    p = MathematicalProgram()
    x = p.NewContinuousVariables(2)
    b = p.NewBinaryVariables(2)
    p.AddQuadraticCost((x[0] - 3) ** 2 + (x[1] + 2) ** 2 + b[0] + 2 * b[1])
    p.AddLinearConstraint(x[0] - M * b[0] <= 1)
    p.AddLinearConstraint(-x[1] - M * b[1] <= 0.5)
    p.AddBoundingBoxConstraint(-10, 10, x)
    if fixed is not None:
        p.AddBoundingBoxConstraint(np.array(fixed, float), np.array(fixed, float), b)
    return p


def _bigm_indicator(M, fixed=None):
    """|x_i| <= M b_i, at most two b on, x unbounded otherwise: optimum -15.5 at b = (1, 1, 0)."""
    p = MathematicalProgram()
    x = p.NewContinuousVariables(3)
    b = p.NewBinaryVariables(3)
    p.AddQuadraticCost(np.eye(3), -np.array([5.0, 4.0, 3.0]), x)
    p.AddLinearCost(np.array([3.0, 2.0, 1.0]), b)
    for i in range(3):
        p.AddLinearConstraint(x[i] - M * b[i] <= 0)
        p.AddLinearConstraint(-x[i] - M * b[i] <= 0)
    p.AddLinearConstraint(b[0] + b[1] + b[2] <= 2)
    if fixed is not None:
        p.AddBoundingBoxConstraint(np.array(fixed, float), np.array(fixed, float), b)
    return p


BIGM = [(f, M, fx) for f in (_bigm_pair, _bigm_indicator) for M in (1e6, 1e8)
        for fx in (None, "opt")]


@pytest.mark.parametrize("build,M,fix", BIGM,
                         ids=[f"{f.__name__[1:]}-{M:g}-{fx or 'free'}" for f, M, fx in BIGM])
def test_huge_big_m_correct_or_clear_failure(build, M, fix):
    fixed = None if fix is None else ((1, 1) if build is _bigm_pair else (1, 1, 0))
    prog = build(M, fixed)
    ref = _reference(prog)
    assert np.isfinite(ref)
    res = _solve(prog)
    # never a wrong "optimal", never "infeasible" / "unbounded" for a feasible bounded program
    assert res.status in ("optimal", "error", "time_limit_incumbent", "node_limit_incumbent",
                          "time_limit_no_incumbent", "node_limit_no_incumbent"), res.detail
    if res.status == "optimal":
        assert res.mip_gap <= 1e-3
        tol = max(1e-5, 1.01 * res.mip_gap)
        assert abs(res.get_optimal_cost() - ref) <= tol * max(1.0, abs(ref)), \
            (res.get_optimal_cost(), ref, res.detail)
    if res.is_success():
        assert res.get_optimal_cost() >= ref - 1e-5 * max(1.0, abs(ref))
        assert extract(prog).max_violation(res.get_x_val()) <= 1e-6
    else:
        assert res.get_optimal_cost() == np.inf and np.all(np.isnan(res.get_x_val()))


def test_moderate_big_m_still_solved_exactly():
    prog = _bigm_indicator(1e6)
    _assert_matches(_solve(prog), prog, _reference(prog))


# ----------------------------------------------------------------------------- bad data
def _cont_bin():
    p = MathematicalProgram()
    x = p.NewContinuousVariables(1)
    b = p.NewBinaryVariables(1)
    p.AddQuadraticCost(x[0] ** 2 + 0.0 * b[0])
    return p, x, b


def conflicting_box():
    p, x, b = _cont_bin()
    p.AddBoundingBoxConstraint(2, 1, x[0])
    return p


def conflicting_two_boxes():
    p, x, b = _cont_bin()
    p.AddBoundingBoxConstraint(2, 3, x[0])
    p.AddBoundingBoxConstraint(0, 1, x[0])
    return p


def conflicting_row():
    p, x, b = _cont_bin()
    p.AddLinearConstraint(np.array([[1.0, 1.0]]), [3.0], [1.0], [x[0], b[0]])
    return p


def conflicting_binary_box():
    p, x, b = _cont_bin()
    p.AddBoundingBoxConstraint(1, 0, b[0])
    return p


def binary_empty_domain():
    p, x, b = _cont_bin()
    p.AddBoundingBoxConstraint(0.2, 0.8, b[0])
    return p


@pytest.mark.parametrize("build", [conflicting_box, conflicting_two_boxes, conflicting_row,
                                   conflicting_binary_box, binary_empty_domain],
                         ids=lambda f: f.__name__)
def test_conflicting_bounds(build):
    try:
        res = _solve(build())
    except ValueError:
        return
    assert res.status == "infeasible" and not res.is_success()


def nan_linear_cost():
    p, x, b = _cont_bin()
    p.AddLinearCost(np.array([np.nan]), x)
    return p


def nan_cost_constant():  # every point's cost is NaN: an error, not "infeasible"
    p, x, b = _cont_bin()
    p.AddLinearCost(np.array([1.0]), np.nan, x)
    return p


def nan_quadratic_vector():
    p, x, b = _cont_bin()
    p.AddQuadraticCost(np.array([[1.0]]), np.array([np.nan]), x)
    return p


def nan_hessian():  # OSQP's setup would raise OSQPException
    p, x, b = _cont_bin()
    p.AddQuadraticCost(np.array([[np.nan]]), np.array([0.0]), x, is_convex=True)
    return p


def nan_hessian_unflagged():
    p, x, b = _cont_bin()
    p.AddQuadraticCost(np.array([[np.nan]]), np.array([0.0]), x)
    return p


def inf_linear_cost():
    p, x, b = _cont_bin()
    p.AddLinearCost(np.array([np.inf]), x)
    return p


def nan_row_bound_via_set_bounds():  # Drake checks bounds at construction, not in set_bounds
    p, x, b = _cont_bin()
    c = p.AddLinearConstraint(np.array([[1.0, 1.0]]), [-np.inf], [1.0], [x[0], b[0]])
    c.evaluator().set_bounds([-np.inf], [np.nan])
    return p


@pytest.mark.parametrize("build", [nan_linear_cost, nan_cost_constant, nan_quadratic_vector,
                                   nan_hessian, nan_hessian_unflagged, inf_linear_cost,
                                   nan_row_bound_via_set_bounds], ids=lambda f: f.__name__)
def test_non_finite_coefficients_raise(build):
    with pytest.raises(ValueError, match="non-finite"):
        solve(build(), backend="bnb", time_limit_s=TL, node_limit=NL)


@pytest.mark.parametrize("field", ["A", "l", "xu", "q"])
def test_non_finite_miqp_data_raises(field):
    d = extract(fixed_by_equality_sum())
    if field == "A":
        d.A.data[0] = np.nan
    else:
        getattr(d, field)[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        solve_data(d, "bnb", time_limit_s=TL, node_limit=NL)


# ----------------------------------------------------------------------------- limits
@pytest.fixture(scope="module")
def hard():
    d = random_miqp(1, nc=20, nb=30, n_ineq=40, n_eq=3)  # hundreds of nodes to prove optimal
    return d, build_prog(d)[0]


@pytest.mark.parametrize("node_limit", [1, 2, 5])
@pytest.mark.parametrize("guess", [False, True])
def test_node_limit_on_hard_instance(hard, node_limit, guess):
    d, prog = hard
    x0 = d["x0"] if guess else None   # a feasible point: the first incumbent
    res = _solve(prog, tl=30.0, nl=node_limit, initial_guess=x0)
    assert res.status in ("node_limit_incumbent", "node_limit_no_incumbent"), res.detail
    assert res.nodes <= max(node_limit + 1, 3), res.nodes
    if guess:
        assert res.status == "node_limit_incumbent" and res.is_success()
        assert extract(prog).max_violation(res.get_x_val()) <= 1e-6


@pytest.mark.parametrize("tl", [0.0, 0.01])
def test_tiny_time_limit_returns_promptly(hard, tl):
    d, prog = hard
    t = time.perf_counter()
    res = solve(prog, backend="bnb", time_limit_s=tl)
    el = time.perf_counter() - t
    assert el < tl + 0.25, el
    assert res.status in ("time_limit_incumbent", "time_limit_no_incumbent"), res.detail
    assert res.is_success() == (res.status == "time_limit_incumbent")


def test_time_limit_beats_node_limit_on_hard_instance(hard):
    # The proof takes ~0.3 s and hundreds of nodes with the DAQP engine on an idle machine, so a
    # limit of a few nodes' worth of time must stop it first, whatever the machine's speed.
    d, prog = hard
    full = _solve(prog, tl=None, nl=10**6)
    assert full.status == "optimal" and full.nodes > 50, full.detail
    res = _solve(prog, tl=0.005, nl=10**6)
    assert res.status.startswith("time_limit_"), res.detail
    assert res.nodes < full.nodes
