"""Random MIQPs as plain numpy data and as Drake programs: enumeration-sized ones with big-M
binaries, and MPC-like programs with dynamics equalities (`mpc_miqp`).  The instances the
solver tests check every backend on, and `analysis/generic_bnb.py` times."""
import numpy as np
from pydrake.solvers import MathematicalProgram


def random_miqp(seed, nc=4, nb=5, n_ineq=6, n_eq=1, bigm=True, binaries=True, psd_binary=False):
    """Random feasible MIQP as plain numpy data.

    Returns dict with P, q, c, A_ineq, b_ineq (A x <= b), E, e (E x = e),
    xl, xu (bounds of continuous part); x ordered [continuous, binary].
    """
    rng = np.random.default_rng(seed)
    n = nc + nb
    M = rng.standard_normal((n, n))
    P = M @ M.T / n + 0.1 * np.eye(n)
    if not psd_binary:
        # purely linear in the binaries in part of the instances
        P[nc:, :] *= 0.3
        P[:, nc:] *= 0.3
        P += 0.01 * np.eye(n)
    q = rng.standard_normal(n) * 3
    c = float(rng.standard_normal())
    x0 = np.concatenate([rng.uniform(-2, 2, nc), rng.integers(0, 2, nb)])
    A = rng.standard_normal((n_ineq, n))
    b = A @ x0 + rng.uniform(0.0, 1.0, n_ineq)
    rows, rhs = [A], [b]
    if bigm:
        Mbig = 10.0
        for i in range(min(nc, nb)):
            r = np.zeros(n); r[i] = 1.0; r[nc + i] = -Mbig          # x_i <= M b_i
            rows.append(r[None]); rhs.append([max(0.0, x0[i] - Mbig * x0[nc + i]) + 0.0])
            r2 = np.zeros(n); r2[i] = -1.0; r2[nc + i] = -Mbig        # -x_i <= M b_i
            rows.append(r2[None]); rhs.append([max(0.0, -x0[i] - Mbig * x0[nc + i])])
        # a cardinality row: at most nb-1 binaries on
        r = np.zeros(n); r[nc:] = 1.0
        rows.append(r[None]); rhs.append([max(nb - 1, x0[nc:].sum())])
    A = np.vstack(rows)
    b = np.concatenate([np.ravel(v) for v in rhs])
    E = rng.standard_normal((n_eq, n)) if n_eq else np.zeros((0, n))
    if n_eq:
        E[:, nc:] = np.round(E[:, nc:])
    e = E @ x0
    xl = np.full(nc, -5.0)
    xu = np.full(nc, 5.0)
    return dict(P=P, q=q, c=c, A=A, b=b, E=E, e=e, xl=xl, xu=xu, nc=nc, nb=nb, x0=x0)


def build_prog(d, binaries=True, fixed=None, convex_flag=None):
    """Drake program of the instance; ``fixed`` fixes the binary part (continuous vars)."""
    prog = MathematicalProgram()
    xc = prog.NewContinuousVariables(d["nc"], "x")
    if binaries and fixed is None:
        xb = prog.NewBinaryVariables(d["nb"], "b")
    else:
        xb = prog.NewContinuousVariables(d["nb"], "b")
        if fixed is not None:
            prog.AddBoundingBoxConstraint(fixed, fixed, xb)
        else:
            prog.AddBoundingBoxConstraint(0, 1, xb)
    x = np.concatenate([xc, xb])
    prog.AddQuadraticCost(d["P"], d["q"], d["c"], x, is_convex=True if convex_flag is None
                          else convex_flag)
    prog.AddLinearConstraint(d["A"], np.full(len(d["b"]), -np.inf), d["b"], x)
    if len(d["e"]):
        prog.AddLinearEqualityConstraint(d["E"], d["e"], x)
    prog.AddBoundingBoxConstraint(d["xl"], d["xu"], xc)
    return prog, x


def mpc_miqp(seed=0, N=30, M=50.0):
    """MPC-like MIQP: two double integrators, big-M 'pass before or above' binaries.

    Variables: states (N+1)*4 (defined by dynamics equalities), inputs N*2,
    binaries N.  Returns (prog, dict of variable arrays).
    """
    rng = np.random.default_rng(seed)
    dt = 0.2
    Ad = np.array([[1, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1.0]])
    Bd = np.array([[0.5 * dt**2, 0], [dt, 0], [0, 0.5 * dt**2], [0, dt]])
    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(N + 1, 4, "X")
    U = prog.NewContinuousVariables(N, 2, "U")
    Bv = prog.NewBinaryVariables(N, "z")
    x0 = np.array([0.0, 2.0 + rng.uniform(0, 1), 0.0, 0.0])
    prog.AddLinearEqualityConstraint(np.eye(4), x0, X[0])
    for k in range(N):
        prog.AddLinearEqualityConstraint(
            np.hstack([Ad, Bd, -np.eye(4)]), np.zeros(4),
            np.concatenate([X[k], U[k], X[k + 1]]))
        prog.AddBoundingBoxConstraint(-3, 3, U[k])
    xo = 3.0 + rng.uniform(0, 1)
    yo = 1.0 + rng.uniform(0, 0.5)
    for k in range(1, N + 1):
        # x_k <= xo + M z  and  y_k >= yo - M (1 - z)
        prog.AddLinearConstraint(X[k, 0] - M * Bv[k - 1] <= xo)
        prog.AddLinearConstraint(X[k, 2] - M * Bv[k - 1] >= yo - M)
        prog.AddBoundingBoxConstraint(-1, 4, X[k, 2])
        prog.AddBoundingBoxConstraint(-5, 5, X[k, [1, 3]])
    xref = np.array([8.0, 2.0, 0.0, 0.0])
    for k in range(1, N + 1):
        prog.AddQuadraticErrorCost(np.diag([1.0, 0.1, 2.0, 0.1]), xref, X[k])
    for k in range(N):
        prog.AddQuadraticCost(0.2 * np.eye(2), np.zeros(2), U[k], is_convex=True)
        prog.AddLinearCost(0.05 * Bv[k])
    return prog, dict(X=X, U=U, Z=Bv)
