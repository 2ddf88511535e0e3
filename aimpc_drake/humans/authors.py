"""The paper authors' imputation, re-implemented as a reference (not their code; from reading
``src/expt{3,4}/src/imputer.cpp``, ``planner{3,4}.cpp`` and ``jointmpc.h`` of their repository).

**Their program** (one per window, Gurobi, ``TimeLimit 0.1 s``; if not optimal: 50/50)::

    min over alpha_1, alpha_2 in [0, 100], alpha_1 + alpha_2 = 100,
             lambda(t) >= 0, nu_0(t) >= 0, nu_1(t), nu_2(t) free,   t = 0..r-1 (r = 6 rows):
    sum_t  (c_1(t) - 2 d(t) lambda(t) / L^2 + nu_0(t))^2 + (c_2(t) + nu_1(t))^2
         + (2 alpha_2 a(t) + nu_2(t))^2 + (dt nu_2(t) / tau)^2
         + (lambda(t) g(t))^2,
    g(t) = 1 - (d(t) / L^2)^2 - ((2 - l_ego(t)) / W^2)^2,

with ``d = s_NV - s_ego``, ``a`` the NV's logged (unsigned) acceleration, ``l_ego`` the ego's
lane in their numbering (1 its own, 2 the NV's), ``L = 2.5 m``, ``W = 0.25``, ``dt = 0.2 s``,
``tau = 0.275 s``, and

* expt4 (:data:`EXPT4`): ``c_1 = 2 alpha_1 d`` and ``c_2 = 0``: alpha_1 weighs *proximity*
  (the squared NV-ego gap), alpha_2 the acceleration;
* expt3 (:data:`EXPT3`): ``c_1 = 0`` and ``c_2 = 2 alpha_1 (v - 10)``: alpha_1 weighs the speed.

The window is the last r = 6 log rows (wall-clock rows, not simulation ticks: two or three NV
ticks), every 6 rows from the file's first row, not overlapping; the value is used (and logged)
from the row that closes the window.

**Its solution in closed form.**  The program separates per row.  nu_1 is free, so the speed
row is always zero (expt3's alpha_1 never enters the objective).  The acceleration rows give,
after minimising over nu_2, ``alpha_2^2 * 4 a^2 c / (1 + c)``, ``c = (dt / tau)^2``.  The
proximity rows: with ``d <= 0`` (NV behind the ego) ``nu_0 >= 0`` cancels them; with ``d > 0``
the best ``lambda >= 0`` leaves ``alpha_1^2 * 4 d^2 g^2 / (k^2 + g^2)``, ``k = 2 d / L^2``.  So
the objective is ``A alpha_1^2 + B alpha_2^2`` and, on ``alpha_1 + alpha_2 = 100``,

    alpha_1 = 100 B / (A + B),   alpha_2 = 100 A / (A + B),

unique unless ``A + B = 0`` (then every split is optimal).  In expt3 ``A = 0``: alpha = (100, 0)
whenever the NV accelerated at all.  :func:`authors_program_qp` solves the program itself (Drake,
Clarabel) to check the closed form (tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .hil_log import HilLog

# The authors' constants (their code, not choices of this project).
R_ROWS = 6              # imputer.h: r, rows per window
ALPHA_SCALE = 100.0     # imputer.h: alpha_scale
L_HALF_M = 2.5          # imputer.h: L = 5 / 2, "vehicle length / 2"
W_HALF = 0.25           # imputer.h: W = 0.5 / 2, "vehicle width wrt lane width / 2"
DT_S = 0.2              # jointmpc.h: dt, the sampling time their KKT rows assume
TAU_S = 0.275           # jointmpc.h: tau, the acceleration lag
V_REF_M_S = 10.0        # imputer.h (expt3): vref_
EXPT3, EXPT4 = "expt3", "expt4"
#: The imputer program each experiment's planner ran (expt5's imputer.cpp is expt4's).
IMPUTER_OF = {"expt3": EXPT3, "expt4": EXPT4, "expt5": EXPT4}
#: A + B below which the program has no unique optimum in practice: its objective then varies
#: by less than (A + B) 100^2 = 1e-4 over the whole simplex, below Gurobi's tolerances, so every
#: split is optimal to the solver (windows with a NV behind the ego and |a| ~ 1e-5 m/s^2).
UNIQUE_MIN = 1e-8
#: Gurobi's default barrier convergence tolerance (relative primal-dual gap), ``BarConvTol``.
GUROBI_BAR_CONV_TOL = 1e-8


@dataclass(frozen=True)
class AuthorsFit:
    """One window of the authors' imputer: ``alpha`` (2,) on their scale of 100, ``unique``
    whether the program has a unique optimum (``A + B >= UNIQUE_MIN``), ``A``, ``B`` its
    objective's coefficients."""

    alpha: np.ndarray
    unique: bool
    A: float
    B: float

    @property
    def solver_bound(self) -> float:
        """How far from the optimum a solver stopping at a relative objective gap
        ``GUROBI_BAR_CONV_TOL`` may leave alpha: ``(A + B) delta^2 = tol J*``, ``J* = 100^2 A B
        / (A + B)``, so ``delta = 100 sqrt(tol A B) / (A + B)``."""
        total = self.A + self.B
        if total <= 0:
            return math.inf
        return ALPHA_SCALE * math.sqrt(GUROBI_BAR_CONV_TOL * self.A * self.B) / total


def _check(nv: np.ndarray, ego: np.ndarray, variant: str) -> tuple[np.ndarray, np.ndarray]:
    if variant not in (EXPT3, EXPT4):
        raise ValueError(f"variant = {variant!r}: allowed {EXPT3!r} or {EXPT4!r}")
    nv = np.asarray(nv, dtype=float)
    ego = np.asarray(ego, dtype=float)
    if nv.ndim != 2 or nv.shape[1] < 3 or ego.shape[0] != nv.shape[0] or ego.shape[1] < 4:
        raise ValueError(f"nv (r, 3) and ego (r, >= 4) rows expected, got {nv.shape}, "
                         f"{ego.shape}")
    return nv, ego


def authors_impute(nv: np.ndarray, ego: np.ndarray, variant: str = EXPT4) -> AuthorsFit:
    """The authors' imputed weights for one window, in closed form (module docstring).

    ``nv``: (r, 3) rows ``[s, v, a]`` as logged (``a`` unsigned); ``ego``: (r, 5) rows
    ``[s, v, a, l, r_l]`` with ``l`` in the AUTHORS' lane numbering (1 the ego's lane).
    """
    nv, ego = _check(nv, ego, variant)
    c = (DT_S / TAU_S) ** 2
    B = float(np.sum(4.0 * nv[:, 2] ** 2 * c / (1.0 + c)))
    A = 0.0
    if variant == EXPT4:
        d = nv[:, 0] - ego[:, 0]
        g = 1.0 - (d / L_HALF_M ** 2) ** 2 - ((2.0 - ego[:, 3]) / W_HALF ** 2) ** 2
        k = 2.0 * d / L_HALF_M ** 2
        pos = (d > 0) & (g != 0)
        A = float(np.sum(4.0 * d[pos] ** 2 * g[pos] ** 2 / (k[pos] ** 2 + g[pos] ** 2)))
    total = A + B
    if not total >= UNIQUE_MIN:
        return AuthorsFit(np.full(2, ALPHA_SCALE / 2), False, A, B)
    return AuthorsFit(np.array([ALPHA_SCALE * B / total, ALPHA_SCALE * A / total]), True, A, B)


def authors_program_qp(nv: np.ndarray, ego: np.ndarray, variant: str = EXPT4) -> np.ndarray:
    """The authors' program solved as written (all multipliers as variables, Drake's Clarabel);
    returns alpha (2,).  Slow; for checking :func:`authors_impute`."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    nv, ego = _check(nv, ego, variant)
    r = nv.shape[0]
    prog = MathematicalProgram()
    al = prog.NewContinuousVariables(2, "alpha")
    lam = prog.NewContinuousVariables(r, "lambda")
    nu = prog.NewContinuousVariables(3, r, "nu")
    prog.AddBoundingBoxConstraint(0.0, ALPHA_SCALE, al)
    prog.AddLinearEqualityConstraint(al[0] + al[1] == ALPHA_SCALE)
    prog.AddBoundingBoxConstraint(0.0, np.inf, lam)
    prog.AddBoundingBoxConstraint(0.0, np.inf, nu[0])
    L2, W2 = L_HALF_M ** 2, W_HALF ** 2
    for t in range(r):
        d = nv[t, 0] - ego[t, 0]
        g = 1.0 - (d / L2) ** 2 - ((2.0 - ego[t, 3]) / W2) ** 2
        c1 = 2 * al[0] * d if variant == EXPT4 else 0.0
        c2 = 2 * al[0] * (nv[t, 1] - V_REF_M_S) if variant == EXPT3 else 0.0
        for e in (c1 - 2 * d * lam[t] / L2 + nu[0, t], c2 + nu[1, t],
                  2 * al[1] * nv[t, 2] + nu[2, t], -DT_S * nu[2, t] / TAU_S, lam[t] * g):
            prog.AddQuadraticCost(e * e, is_convex=True)
    res = ClarabelSolver().Solve(prog)
    if not res.is_success():
        raise RuntimeError(f"Clarabel: {res.get_solution_result()}")
    return np.asarray(res.GetSolution(al), dtype=float)


@dataclass(frozen=True)
class WindowCheck:
    """One window of a log: ``row`` (0-based file row closing it), the logged and the
    re-computed alpha, and whether the program has a unique optimum there."""

    row: int
    logged: np.ndarray
    reference: np.ndarray
    unique: bool
    solver_bound: float = math.inf    # AuthorsFit.solver_bound
    rounding_bound: float = math.inf  # _rounding_bound (computed for unmatched windows only)

    @property
    def error(self) -> float:
        return float(np.max(np.abs(self.logged - self.reference)))


MATCH_TOL = 1e-3      # the cross-check's target: |logged - recomputed| <= 1e-3 (scale 100)
ROUNDING_DRAWS = 100  # perturbations per unmatched window in the rounding bound


def cross_check(log: HilLog, variant: str | None = None, seed: int = 0) -> list[WindowCheck]:
    """Re-compute the authors' alpha for every window of ``log`` (rows 6j .. 6j+5 of the file,
    the value logged on row 6j+5) from the logged rows, as their planner saw them (authors'
    lanes, unsigned acceleration).  ``variant`` defaults to the log's experiment.  Windows
    whose recomputed value misses the logged one by more than ``MATCH_TOL`` get the two
    bounds of :class:`WindowCheck` (``seed`` draws the rounding perturbations)."""
    if log.alphas is None:
        raise ValueError(f"{log.path}: layout {log.layout.name} has no logged alphas")
    variant = variant or IMPUTER_OF.get(log.experiment or "", log.experiment)
    if variant not in (EXPT3, EXPT4):
        raise ValueError(f"{log.path}: which imputer wrote it? experiment {log.experiment!r}; "
                         f"pass variant 'expt3' or 'expt4'")
    ego = log.group(0)
    nv = log.group(2)[:, :3]  # s, v, |a| (the s,v,a,l layouts)
    al = log.group(4)
    rng = np.random.default_rng(seed)
    out = []
    for end in range(R_ROWS - 1, log.rows.shape[0], R_ROWS):
        sl = slice(end - R_ROWS + 1, end + 1)
        fit = authors_impute(nv[sl], ego[sl], variant)
        miss = float(np.max(np.abs(al[end] - fit.alpha))) > MATCH_TOL
        out.append(WindowCheck(end, al[end].copy(), fit.alpha, fit.unique, fit.solver_bound,
                               _rounding_bound(nv[sl], ego[sl], al[end], fit, variant, rng)
                               if miss else math.inf))
    return out


def _half_unit(x: np.ndarray) -> np.ndarray:
    """Half a unit of the 6th significant digit (C++ stream default precision of the logs)."""
    x = np.abs(np.asarray(x, dtype=float))
    e = np.floor(np.log10(np.where(x > 0, x, 1.0)))
    return np.where(x > 0, 0.5 * 10.0 ** (e - 5), 0.0)


def _rounding_bound(nv, ego, logged, fit: AuthorsFit, variant: str, rng,
                    draws: int = ROUNDING_DRAWS) -> float:
    """The largest change of alpha over ``draws`` perturbations of the window's inputs within
    their printed precision, plus the rounding of the logged alpha itself: how far the logged
    value may be from the recomputed one because the log holds 6 significant digits."""
    spread = 0.0
    for _ in range(draws):
        n2 = nv + rng.uniform(-1, 1, nv.shape) * _half_unit(nv)
        e2 = ego + rng.uniform(-1, 1, ego.shape) * _half_unit(ego)
        spread = max(spread, float(np.max(np.abs(authors_impute(n2, e2, variant).alpha
                                                  - fit.alpha))))
    return spread + float(np.max(_half_unit(logged)))


def summarise(checks: list[WindowCheck], tol: float = MATCH_TOL) -> dict:
    """Counts of a cross-check: windows, with a unique optimum, matched within ``tol``, and
    the unmatched ones explained by the solver's tolerance and the log's rounding."""
    uniq = [c for c in checks if c.unique]
    miss = [c for c in uniq if c.error > tol]
    ok = [c.error <= c.solver_bound + c.rounding_bound for c in miss]
    return {"windows": len(checks), "unique": len(uniq),
            "matched": len(uniq) - len(miss),
            "matched_fraction": (len(uniq) - len(miss)) / len(uniq) if uniq else None,
            "unmatched": len(miss), "unmatched_explained": int(sum(ok)),
            "unmatched_max_error": max((c.error for c in miss), default=0.0),
            "not_unique": len(checks) - len(uniq),
            "not_unique_max_error": max((c.error for c in checks if not c.unique),
                                        default=0.0),
            "unexplained": [(c.row, c.error, c.solver_bound + c.rounding_bound)
                            for c, good in zip(miss, ok) if not good]}
