"""Fast extraction of the matrix form of a mixed-binary convex QP.

A :class:`pydrake.solvers.MathematicalProgram` with continuous and binary
decision variables, linear (in)equality / bounding-box constraints and convex
quadratic / linear costs is turned into the canonical form

.. math::

    \\min_x \\; \\tfrac12 x^T P x + q^T x + c
    \\quad \\text{s.t.} \\quad l \\le A x \\le u,\\;
    x_{lb} \\le x \\le x_{ub},\\; x_j \\in \\{0, 1\\}\\; (j \\in \\mathcal{B})

with ``x`` ordered like ``prog.decision_variables()``.

Programs are typically built once and updated every MPC step, so the
*structure* (variable-index map of every binding, row offsets) is cached per
program object in a :class:`weakref.WeakKeyDictionary`; the cache is keyed by
the program and validated against the number of decision variables and the
number of bindings of every kind.  Coefficient and bound *values* are re-read
on every call.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import scipy.sparse as sp

from pydrake.symbolic import Variable

__all__ = ["MiqpData", "extract", "check_finite", "UNSUPPORTED_ACCESSORS", "INF"]

#: Bounds with a magnitude at or above this are treated as infinite.
INF = 1e20

#: Accessors of ``MathematicalProgram`` that list bindings we cannot handle.
UNSUPPORTED_ACCESSORS = (
    ("generic_constraints", "generic (nonlinear) constraint"),
    ("quadratic_constraints", "quadratic constraint"),
    ("lorentz_cone_constraints", "Lorentz cone constraint"),
    ("rotated_lorentz_cone_constraints", "rotated Lorentz cone constraint"),
    ("positive_semidefinite_constraints", "positive semidefinite constraint"),
    ("linear_matrix_inequality_constraints", "linear matrix inequality constraint"),
    ("exponential_cone_constraints", "exponential cone constraint"),
    ("linear_complementarity_constraints", "linear complementarity constraint"),
    ("generic_costs", "generic (nonlinear) cost"),
    ("l2norm_costs", "L2-norm cost"),
)


@dataclass
class MiqpData:
    """Canonical matrix form of a mixed-binary convex QP.

    Attributes
    ----------
    P : scipy.sparse.csc_matrix
        Symmetric positive semidefinite Hessian, shape ``(n, n)``.
    q : numpy.ndarray
        Linear cost, shape ``(n,)``.
    c : float
        Constant cost term.
    A : scipy.sparse.csc_matrix
        General linear constraint rows, shape ``(m, n)``.
    l, u : numpy.ndarray
        Row bounds (``-inf`` / ``inf`` allowed), shape ``(m,)``.
    xl, xu : numpy.ndarray
        Variable bounds, shape ``(n,)``; binaries are intersected with [0, 1].
    binary : numpy.ndarray
        Sorted integer indices of the binary variables.
    """

    P: sp.csc_matrix
    q: np.ndarray
    c: float
    A: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray
    xl: np.ndarray
    xu: np.ndarray
    binary: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.q.shape[0]

    @property
    def m(self) -> int:
        """Number of general constraint rows."""
        return self.l.shape[0]

    def objective(self, x: np.ndarray) -> float:
        """Evaluate the cost ``0.5 x'Px + q'x + c``."""
        return float(0.5 * x @ (self.P @ x) + self.q @ x + self.c)

    def max_violation(self, x: np.ndarray) -> float:
        """Largest absolute violation of rows, variable bounds and binarity."""
        v = 0.0
        if self.m:
            Ax = self.A @ x
            v = max(v, float(np.max(np.maximum(Ax - self.u, self.l - Ax), initial=0.0)))
        v = max(v, float(np.max(np.maximum(x - self.xu, self.xl - x), initial=0.0)))
        if self.binary.size:
            xb = x[self.binary]
            v = max(v, float(np.max(np.abs(xb - np.round(xb)), initial=0.0)))
        return v


def check_finite(data: "MiqpData") -> None:
    """Raise ``ValueError`` if a coefficient of ``data`` is NaN or infinite.

    Cost and constraint coefficients (``P, q, c, A``) must be finite; row and
    variable bounds may be infinite but not NaN.  Drake rejects most of these
    when a binding is built, but not all (e.g. ``set_bounds`` with NaN, NaN /
    inf cost vectors); without this check they reached OSQP and came back as a
    misleading ``infeasible`` / ``error`` status or an ``OSQPException``.
    """
    bad = []
    for name, arr in (("quadratic cost matrix P", data.P.data), ("linear cost q", data.q),
                      ("constant cost c", np.array([data.c])),
                      ("constraint matrix A", data.A.data)):
        if not np.all(np.isfinite(arr)):
            bad.append(name)
    for name, arr in (("constraint lower bounds", data.l), ("constraint upper bounds", data.u),
                      ("variable lower bounds", data.xl), ("variable upper bounds", data.xu)):
        if np.any(np.isnan(arr)):
            bad.append(name)
    if bad:
        raise ValueError("aimpc_drake.solvers: non-finite program data (NaN, or inf where "
                         "only finite values are allowed) in: " + ", ".join(bad))


class _Structure:
    """Cached structural information for one program."""

    __slots__ = ("signature", "n", "binary", "quad", "lin_cost", "lin", "bbox",
                 "m", "var_index", "decision_variables", "solver_cache")

    def __init__(self):
        self.solver_cache = {}


_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _signature(prog, lists):
    return (prog.num_vars(),) + tuple(len(b) for b in lists)


def check_supported(prog):
    bad = []
    for name, label in UNSUPPORTED_ACCESSORS:
        acc = getattr(prog, name, None)
        if acc is not None:
            k = len(acc())
            if k:
                bad.append(f"{k} {label}(s)")
    if bad:
        raise ValueError(
            "aimpc_drake.solvers supports only linear (equality / bounding-box) "
            "constraints and convex quadratic / linear costs; the program has "
            "unsupported: " + ", ".join(bad))


def _index_map(prog, binding):
    idx = np.asarray(prog.FindDecisionVariableIndices(binding.variables()), dtype=np.int64)
    unique = np.unique(idx).size == idx.size
    return idx, unique


def _build_structure(prog, lists, sig) -> _Structure:
    quad, lcost, lin, leq, bbox = lists
    # Detect kinds of bindings not enumerated by UNSUPPORTED_ACCESSORS.
    n_cons = len(prog.GetAllConstraints())
    n_costs = len(prog.GetAllCosts())
    if n_cons != len(lin) + len(leq) + len(bbox) or n_costs != len(quad) + len(lcost):
        raise ValueError(
            "aimpc_drake.solvers: the program contains constraints or costs of an "
            "unsupported kind (only linear constraints and convex quadratic / "
            "linear costs are supported)")
    s = _Structure()
    s.signature = sig
    dv = prog.decision_variables()
    s.decision_variables = dv
    s.n = len(dv)
    types = [v.get_type() for v in dv]
    allowed = (Variable.Type.CONTINUOUS, Variable.Type.BINARY)
    for v, t in zip(dv, types):
        if t not in allowed:
            raise ValueError(
                f"aimpc_drake.solvers: decision variable {v} has unsupported type "
                f"{t} (only CONTINUOUS and BINARY are supported)")
    s.binary = np.array([i for i, t in enumerate(types) if t == Variable.Type.BINARY],
                        dtype=np.int64)
    s.var_index = {v.get_id(): i for i, v in enumerate(dv)}
    s.quad = [_index_map(prog, b) for b in quad]
    s.lin_cost = [_index_map(prog, b) for b in lcost]
    s.bbox = [_index_map(prog, b) for b in bbox]
    rows = []
    off = 0
    for b in list(lin) + list(leq):
        idx, uniq = _index_map(prog, b)
        k = b.evaluator().num_constraints()
        rows.append((idx, uniq, off, k))
        off += k
    s.lin = rows
    s.m = off
    return s


def get_structure(prog) -> _Structure:
    """Return the cached structure of ``prog`` (building it if needed)."""
    lists = (prog.quadratic_costs(), prog.linear_costs(), prog.linear_constraints(),
             prog.linear_equality_constraints(), prog.bounding_box_constraints())
    sig = _signature(prog, lists)
    s = _CACHE.get(prog)
    if s is None or s.signature != sig:
        s = _build_structure(prog, lists, sig)
        _CACHE[prog] = s
    return s, lists


_READ_ONCE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def structure_once(prog) -> _Structure:
    """The structure of a program whose bindings stay fixed after it is built (coefficients and
    bounds may change): checked and read at the first call, afterwards re-read only if the
    number of decision variables changed.  For the structured searches, which read the
    program's bindings once themselves; listing every binding again costs more per solve than
    many of their node QPs."""
    s = _READ_ONCE.get(prog)
    if s is None or s.n != prog.num_vars():
        check_supported(prog)
        s = _READ_ONCE[prog] = get_structure(prog)[0]
    return s


def program_checker(prog, tol: float):
    """``(feasible, objective)`` of a full decision vector through the program's own bindings,
    read once (the structured searches' leaf check; their programs keep their bindings once
    built): ``feasible(x)`` is Drake's ``CheckSatisfied`` over every constraint to ``tol``,
    ``objective(x)`` the sum of every cost's own ``Eval`` at its variables' values, the same
    numbers ``EvalBindings`` returns, without its per-call overhead (about ten times the
    three evaluations of the merge program)."""
    cons, costs = prog.GetAllConstraints(), prog.GetAllCosts()
    parts = [(c.evaluator(), np.asarray(prog.FindDecisionVariableIndices(c.variables()), int))
             for c in costs]

    def feasible(x) -> bool:
        return bool(prog.CheckSatisfied(cons, x, tol))

    def objective(x) -> float:
        return float(np.sum([ev.Eval(x[idx])[0] for ev, idx in parts]))

    return feasible, objective


def extract(prog, check_convex: bool = True) -> MiqpData:
    """Extract the canonical matrix form of ``prog``.

    Parameters
    ----------
    prog : pydrake.solvers.MathematicalProgram
        Program with continuous and binary variables, linear constraints and
        convex quadratic / linear costs.
    check_convex : bool, optional
        If True (default), raise if the assembled Hessian is not PSD.  The
        per-binding ``is_convex()`` flags are used first; an eigenvalue check
        is only run when some binding is flagged non-convex.

    Returns
    -------
    MiqpData
        The matrix form; ``data.meta['structure']`` holds the cached structure.

    Raises
    ------
    ValueError
        If the program contains unsupported constraints, costs or variable
        types, or a non-convex quadratic cost.
    """
    check_supported(prog)
    s, (quad, lcost, lin, leq, bbox) = get_structure(prog)
    n = s.n
    P = np.zeros((n, n))
    q = np.zeros(n)
    c = 0.0
    all_convex = True
    for b, (idx, uniq) in zip(quad, s.quad):
        e = b.evaluator()
        Q = e.Q()
        if uniq:
            P[np.ix_(idx, idx)] += Q
            q[idx] += e.b()
        else:
            ii, jj = np.meshgrid(idx, idx, indexing="ij")
            np.add.at(P, (ii, jj), Q)
            np.add.at(q, idx, e.b())
        c += e.c()
        if not e.is_convex():
            all_convex = False
    for b, (idx, uniq) in zip(lcost, s.lin_cost):
        e = b.evaluator()
        if uniq:
            q[idx] += e.a()
        else:
            np.add.at(q, idx, e.a())
        c += e.b()
    P = 0.5 * (P + P.T)
    if check_convex and not all_convex and n and np.all(np.isfinite(P)):  # NaN: check_finite
        w = np.linalg.eigvalsh(P)
        scale = max(1.0, float(np.max(np.abs(w))))
        if w[0] < -1e-9 * scale:
            raise ValueError(
                "aimpc_drake.solvers: the quadratic cost is not convex "
                f"(smallest Hessian eigenvalue {w[0]:.3g}); only convex quadratic "
                "costs are supported")

    m = s.m
    A = np.zeros((m, n))
    l = np.empty(m)
    u = np.empty(m)
    for b, (idx, uniq, off, k) in zip(list(lin) + list(leq), s.lin):
        e = b.evaluator()
        Ab = e.GetDenseA()
        if uniq:
            A[off:off + k, idx] = Ab
        else:
            for j, col in enumerate(idx):
                A[off:off + k, col] += Ab[:, j]
        l[off:off + k] = e.lower_bound()
        u[off:off + k] = e.upper_bound()

    xl = np.full(n, -np.inf)
    xu = np.full(n, np.inf)
    for b, (idx, uniq) in zip(bbox, s.bbox):
        e = b.evaluator()
        if uniq:
            xl[idx] = np.maximum(xl[idx], e.lower_bound())
            xu[idx] = np.minimum(xu[idx], e.upper_bound())
        else:
            np.maximum.at(xl, idx, e.lower_bound())
            np.minimum.at(xu, idx, e.upper_bound())
    if s.binary.size:
        xl[s.binary] = np.maximum(xl[s.binary], 0.0)
        xu[s.binary] = np.minimum(xu[s.binary], 1.0)
    l[l <= -INF] = -np.inf
    u[u >= INF] = np.inf
    xl[xl <= -INF] = -np.inf
    xu[xu >= INF] = np.inf
    data = MiqpData(P=sp.csc_matrix(P), q=q, c=float(c), A=sp.csc_matrix(A), l=l, u=u,
                    xl=xl, xu=xu, binary=s.binary)
    check_finite(data)
    data.meta["structure"] = s
    return data
