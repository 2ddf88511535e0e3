"""Exact branch-and-bound for mixed-binary convex QPs (the generic ``bnb`` path).

Node-QP engines (``solve_bnb_data(..., engine=)``)
-------------------------------------------------
* ``"daqp"`` (the default, ``engine="auto"``, when DAQP is installed and the program has at most
  ``DAQP_MAX_N`` = 400 variables): the continuous variables defined by equality rows are first
  eliminated (:func:`aimpc_drake.solvers.condense.condense`, QR pivots cached per program), and
  every node QP of the condensed program is solved densely by DAQP's dual active-set method
  (exact optima; a singular Hessian, e.g. a cost linear in the binaries, through DAQP's
  proximal loop).  Rows with equal bounds are equalities.  DAQP's "infeasible" is accepted only
  with a verified certificate or when HiGHS's simplex (scipy ``linprog``) also finds the node
  infeasible; a node DAQP does not settle is solved by OSQP instead; a tree that ends in
  ``error``, or whose point violates the *full* program by more than ``FEAS_TOL``, is re-run with
  the OSQP engine.  Branching: pseudo-costs initialised by strong branching (both children of up
  to ``STRONG_CANDIDATES`` = 8 unscored fractional binaries per node), product score.
* ``"osqp"``: the tree described below on the full program, most-fractional branching.

Limits: the search is exponential in the worst case; the random MIQPs of the tests with up to 30
binaries, and an MPC-like program with 30 big-M binaries (214 variables), are proven
(``analysis/generic_bnb.py``, numbers in docs/performance.md); above ``DAQP_MAX_N`` variables
the OSQP engine is used, about two orders of magnitude slower per node on state-space
programs.

OSQP engine
-----------
* One ``osqp.OSQP`` object is set up per problem structure (it is reused
  across calls when the sparsity patterns of ``P`` and ``A`` are unchanged,
  updating ``q, l, u, Px, Ax`` only).  Variable bounds are identity rows of
  the OSQP constraint matrix, so a node fixes binaries by ``update(l=, u=)``
  only and is warm-started from its parent's primal/dual pair.
* Search: depth-first dive (nearest child first) until the first incumbent,
  then best-first on the node lower bounds.  Branching variable: highest
  ``branch_priority`` among the fractional binaries, ties broken by most
  fractional.  The root relaxation is rounded once as a heuristic and a
  user ``initial_guess`` is rounded and tried as the first incumbent.

Exactness
---------
The search stops with a proven optimum at relative gap ``REL_GAP = 1e-6``:
``incumbent - bound <= 1e-6 * max(1, |incumbent|)``.

Node lower bounds are *valid* although OSQP is a first-order method: a node
bound is not the (approximate) primal objective but the Lagrangian bound
computed from OSQP's dual vector ``y`` (any ``y`` gives a valid bound):

    f(z) >= f(x) + y'Ax - h(y) - |r|_1 * R     for every feasible z,

with ``h(y) = sum_{y_i>0} y_i u_i + sum_{y_i<0} y_i l_i`` (``y`` first clipped
to the right sign where a bound is infinite), ``r = Px + q + A'y`` the dual
residual, which is cancelled exactly through the bound rows of variables with
finite bounds (binaries always).  Only a residual left on variables without
finite bounds is charged with an assumed radius ``R = 10 (1 + |x|_inf)``; after
polishing it is ~1e-12, so in practice the bound is rigorous up to rounding.
A child's bound is also at least its parent's.  A node is pruned when its
bound is ``>= incumbent - 1e-6 max(1, |incumbent|)``, consistent with the
stopping gap.  OSQP runs with ``eps_abs = eps_rel = 1e-7`` and ``polishing=True``
so the bounds are tight.

Every incumbent is the solution of the QP with *all* binaries fixed (by
bounds) to their rounded values, polished, with the binaries then set to
exact 0/1; it is accepted only if it violates no row or bound by more than
``FEAS_TOL = 1e-6`` (a re-solve at tighter tolerance is tried otherwise).
The reported cost is the cost of that very point.

When some node QP can be neither solved accurately nor pruned, the search ends
with a gap above ``REL_GAP``: up to ``MAX_UNRESOLVED_GAP = 1e-3`` the status is
still ``optimal`` (``mip_gap`` and a WARNING in ``detail`` tell; this happens on
the MPC programs at gaps of 1e-6 to 2e-4 with the right incumbent); above it
the status is ``error`` and no point is returned (huge big-M coefficients,
1e6 to 1e8, gave gaps of 0.3 to 1 and once a wrong incumbent).

Primal infeasibility of a node is taken from OSQP's infeasibility status
(the inaccurate variant triggers one cold re-solve with more iterations).
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np

from .condense import condense
from .daqp_qp import HAVE_DAQP, DaqpQP
from .extract import MiqpData, check_finite
from .osqp_qp import FEAS_TOL, OSQP_SETTINGS, OsqpQP  # noqa: F401 (FEAS_TOL, OSQP_SETTINGS re-exported)

__all__ = ["solve_bnb_data", "BnbOutcome", "REL_GAP", "FEAS_TOL", "OSQP_SETTINGS"]

REL_GAP = 1e-6
#: Largest final gap still reported as "optimal" when node QPs were inaccurate (see "Exactness").
MAX_UNRESOLVED_GAP = 1e-3
INT_TOL = 1e-6
STRONG_CANDIDATES = 8  # per node: unscored binaries tried in both directions (DAQP engine only)


class BnbOutcome:
    """Raw outcome of :func:`solve_bnb_data` (before wrapping in MiqpResult).

    Attributes
    ----------
    x : numpy.ndarray or None
        Best feasible point.
    cost : float
        Its cost (``inf`` if none).
    status : str
        Status string (see :mod:`aimpc_drake.solvers.result`).
    nodes : int
        Number of node QPs solved (incl. heuristics).
    bound : float
        Proven lower bound.
    mip_gap : float
        ``(cost - bound) / max(1, |cost|)``.
    detail : str
        Free text.
    """

    def __init__(self, x, cost, status, nodes, bound, detail=""):
        self.x = x
        self.cost = cost
        self.status = status
        self.nodes = nodes
        self.bound = bound
        self.mip_gap = (float("inf") if x is None or not np.isfinite(cost) else
                        max(0.0, (cost - bound) / max(1.0, abs(cost))))
        self.detail = detail


#: Node-QP engine of the generic tree: "auto" = DAQP on the condensed program when DAQP is
#: installed and the program has at most DAQP_MAX_N variables, else OSQP on the full program.
DEFAULT_ENGINE = "auto"
DAQP_MAX_N = 400  # [variables] dense node QPs above this size: OSQP's sparse ADMM instead


def solve_bnb_data(data: MiqpData, time_limit_s=None, initial_guess=None,
                   branch_priority=None, node_limit=None, cache=None,
                   engine: str | None = None) -> BnbOutcome:
    """Branch-and-bound on a :class:`MiqpData` (see the module docstring and `_solve_tree`).

    ``engine``: ``"daqp"`` (dense dual active set on the *condensed* program: the continuous
    variables defined by equality rows are eliminated first, so node QPs have only
    inequalities and bounds), ``"osqp"`` (sparse ADMM on the full program) or ``"auto"``
    (`DEFAULT_ENGINE`: DAQP when installed and ``data.n <= DAQP_MAX_N``).  A DAQP point is
    mapped back to the full variables and accepted only if it satisfies the *full* program
    within ``FEAS_TOL``; otherwise the OSQP tree runs instead.
    """
    engine = engine or DEFAULT_ENGINE
    if engine not in ("auto", "daqp", "osqp"):
        raise ValueError(f"engine {engine!r}: allowed auto, daqp, osqp")
    if engine == "daqp" and not HAVE_DAQP:
        raise ValueError("engine 'daqp': the daqp package is not installed")
    use_daqp = engine == "daqp" or (engine == "auto" and HAVE_DAQP and 0 < data.n <= DAQP_MAX_N)
    if not use_daqp or data.binary.size == 0:
        return _solve_tree(data, time_limit_s, initial_guess, branch_priority, node_limit,
                           cache, OsqpQP)
    t0 = time.perf_counter()
    check_finite(data)
    has_eq = bool(np.any(np.isfinite(data.l) & (data.l == data.u)))
    cd = None
    if has_eq:  # the QR pivots of the elimination are reused across solves of one program
        cd = condense(data, pivots=cache.get("condense_pivots") if cache is not None else None)
        if cache is not None:
            cache["condense_pivots"] = cd.pivots
    work = cd.data if cd is not None else data
    guess = prio = None
    if initial_guess is not None:
        guess = np.asarray(initial_guess, dtype=float).reshape(-1)
        if guess.size != data.n:
            raise ValueError(f"initial_guess must have {data.n} entries, got {guess.size}")
        guess = cd.reduce(guess) if cd is not None else guess
    if branch_priority is not None:
        prio = np.asarray(branch_priority, dtype=float).reshape(-1)
        if prio.size != data.n:
            raise ValueError(f"branch_priority must have one entry per decision variable "
                             f"({data.n}), got {prio.size}")
        prio = prio[cd.keep] if cd is not None else prio
    out = _solve_tree(work, time_limit_s, guess, prio, node_limit, None, DaqpQP)
    label = (f"DAQP, condensed {work.n} of {data.n} variables" if cd is not None
             else "DAQP")
    def osqp_instead(why):
        left = None if time_limit_s is None else max(1e-3, time_limit_s - (time.perf_counter()
                                                                            - t0))
        o2 = _solve_tree(data, left, initial_guess, branch_priority, node_limit, cache, OsqpQP)
        o2.detail = f"{label}: {why}: OSQP tree; " + o2.detail
        return o2

    if out.status == "error":
        # Node QPs DAQP could not settle (ill-conditioned rows, e.g. a big-M of 1e6): the
        # OSQP tree, with what is left of the time limit.
        return osqp_instead(out.detail[:120])
    if out.x is None:
        out.detail = f"{label}; {out.detail}"
        return out
    x = cd.recover(out.x) if cd is not None else np.array(out.x, dtype=float)
    x[data.binary] = np.round(x[data.binary])
    if data.max_violation(x) > FEAS_TOL:
        # Round-off of the elimination: never a point that violates the caller's rows.
        return osqp_instead(f"point violates the full program by {data.max_violation(x):.1e}")
    cost = data.objective(x)
    o = BnbOutcome(x, cost, out.status, out.nodes, min(out.bound, cost), f"{label}; {out.detail}")
    return o


def _solve_tree(data: MiqpData, time_limit_s, initial_guess, branch_priority, node_limit,
                cache, qp_class) -> BnbOutcome:
    """Branch-and-bound on a :class:`MiqpData` (see module docstring).

    Parameters
    ----------
    data : MiqpData
        Canonical problem.
    time_limit_s : float, optional
        Wall-time limit; at the limit the incumbent (if any) is returned.
    initial_guess : array_like, optional
        Full vector; its rounded binaries are tried as the first incumbent and
        it warm-starts the root.
    branch_priority : array_like of int, optional
        One entry per variable, higher branches first (only binaries matter).
    node_limit : int, optional
        Maximum number of nodes (QP solves in the tree).
    cache : dict, optional
        Per-program cache to reuse the OSQP object across calls.

    Returns
    -------
    BnbOutcome
    """
    t0 = time.perf_counter()
    deadline = None if time_limit_s is None else t0 + float(time_limit_s)
    binary = data.binary
    nbin = binary.size
    check_finite(data)  # NaN / inf coefficients: ValueError, not a misleading status
    if np.any(data.xl > data.xu + 1e-12) or (data.m and np.any(data.l > data.u + 1e-12)):
        return BnbOutcome(None, float("inf"), "infeasible", 0, float("inf"),
                          "inconsistent bounds (lower > upper)")
    if data.n == 0:  # OSQP refuses n = 0 (OSQPException); the only point is the empty one
        x = np.zeros(0)
        if data.max_violation(x) > FEAS_TOL:
            return BnbOutcome(None, float("inf"), "infeasible", 0, float("inf"),
                              "no decision variables; a constant row is violated")
        return BnbOutcome(x, float(data.c), "optimal", 0, float(data.c),
                          "no decision variables")
    qp = qp_class(data, cache)
    prio = None
    if branch_priority is not None:
        bp = np.asarray(branch_priority, dtype=float).reshape(-1)
        if bp.size != data.n:
            raise ValueError(f"branch_priority must have one entry per decision variable "
                             f"({data.n}), got {bp.size}")
        prio = bp[binary]
    x_init = None
    if initial_guess is not None:
        x_init = np.asarray(initial_guess, dtype=float).reshape(-1)
        if x_init.size != data.n:
            raise ValueError(f"initial_guess must have {data.n} entries, got {x_init.size}")
        if not np.all(np.isfinite(x_init)):
            x_init = None

    bl0 = np.ceil(data.xl[binary] - 1e-9) if nbin else np.zeros(0)
    bu0 = np.floor(data.xu[binary] + 1e-9) if nbin else np.zeros(0)
    bl0 = np.clip(bl0, 0.0, 1.0)
    bu0 = np.clip(bu0, 0.0, 1.0)
    if np.any(bl0 > bu0):
        return BnbOutcome(None, float("inf"), "infeasible", 0, float("inf"),
                          "binary variable with empty domain")
    nodes = 0
    inc_x = None
    inc_cost = float("inf")
    notes = []
    counter = itertools.count()

    def timed_out():
        return deadline is not None and time.perf_counter() >= deadline

    def tl():
        if deadline is not None:
            qp.set_time_limit(deadline - time.perf_counter())

    def tol():
        return REL_GAP * max(1.0, abs(inc_cost)) if np.isfinite(inc_cost) else 0.0

    def try_incumbent(xb, x0=None, y0=None):
        nonlocal inc_x, inc_cost, nodes
        nodes += 1
        tl()
        sol, cost, lb = qp.fixed_solve(xb, x0, y0)
        if sol is not None and cost < inc_cost:
            inc_x, inc_cost = sol[0], cost
            return True, lb, cost
        return False, lb, (cost if sol is not None else float("inf"))

    # ---- initial guess as first incumbent
    if x_init is not None and nbin:
        xb = np.clip(np.round(x_init[binary]), bl0, bu0)
        ok, _, _ = try_incumbent(xb, x_init)
        notes.append("initial guess accepted" if ok else "initial guess rejected")

    # ---- root
    tl()
    kind, x, y, lb = qp.solve(bl0, bu0, x_init if (x_init is not None and inc_x is None)
                              else None)
    nodes += 1
    if kind == "infeasible":
        return BnbOutcome(None, float("inf"), "infeasible", nodes, float("inf"),
                          "root relaxation infeasible")
    if kind == "unbounded":
        return BnbOutcome(None, -float("inf"), "unbounded", nodes, -float("inf"),
                          "root relaxation unbounded (OSQP dual infeasibility certificate)")
    if kind == "error":
        if timed_out():
            return BnbOutcome(inc_x, inc_cost, "time_limit_incumbent" if inc_x is not None
                              else "time_limit_no_incumbent", nodes, -float("inf"),
                              "time limit during root relaxation")
        return BnbOutcome(inc_x, inc_cost, "error", nodes, -float("inf"),
                          "OSQP failed on the root relaxation")
    if nbin == 0 or np.all(bl0 == bu0):
        sol, cost, lb2 = qp.fixed_solve(bl0, x, y) if nbin else (None, None, None)
        if nbin == 0:
            if data.max_violation(x) <= FEAS_TOL or kind == "ok":
                xx = x
                if data.max_violation(x) > FEAS_TOL:
                    return BnbOutcome(None, float("inf"), "error", nodes, lb,
                                      "QP solution violates constraints by more than 1e-6")
                c = data.objective(xx)
                return BnbOutcome(xx, c, "optimal" if kind == "ok" else "error", nodes,
                                  min(c, lb), "continuous QP (no binaries)")
            return BnbOutcome(None, float("inf"), "error", nodes, lb, "QP not solved accurately")
        nodes += 1
        if sol is None:
            # fixed_solve's second value is then the failure kind; only OSQP's own
            # infeasibility verdict means infeasible (an inaccurate point, e.g. under a
            # huge big-M, is not a proof: the program may be feasible).
            if cost == "infeasible":
                return BnbOutcome(None, float("inf"), "infeasible", nodes, float("inf"),
                                  "all binaries fixed by bounds; QP infeasible")
            if cost == "unbounded":
                return BnbOutcome(None, -float("inf"), "unbounded", nodes, -float("inf"),
                                  "all binaries fixed by bounds; QP unbounded")
            if timed_out():
                return BnbOutcome(None, float("inf"), "time_limit_no_incumbent", nodes,
                                  -float("inf"), "all binaries fixed by bounds; time limit")
            return BnbOutcome(None, float("inf"), "error", nodes, -float("inf"),
                              f"all binaries fixed by bounds; OSQP gave no point within "
                              f"{FEAS_TOL:g} of feasibility ({cost}); ill-conditioned?")
        return BnbOutcome(sol[0], cost, "optimal", nodes, min(cost, max(lb, lb2)),
                          "all binaries fixed by bounds")

    # ---- rounding heuristic at the root
    try_incumbent(np.clip(np.round(x[binary]), bl0, bu0), x, y)

    stack = []   # DFS while no incumbent
    heap = []    # best-first afterwards
    unresolved = float("inf")
    # node: (lb, depth, bl, bu, x, y, solved_tuple_or_None)
    root = (lb, 0, bl0, bu0, x, y, (kind, x, y, lb), None)
    stack.append(root)
    limit_hit = None

    # Pseudo-cost branching with strong-branching initialisation (cheap dense node QPs only):
    # per binary and direction, the mean bound gain per unit change of its relaxed value.
    strong = qp_class is not OsqpQP and nbin > 1
    pc_sum = np.zeros((2, nbin))
    pc_cnt = np.zeros((2, nbin))

    def choose(cand, xb, lb, bl, bu, x, y, pre):
        nonlocal nodes
        f = xb[cand]
        order = cand[np.argsort(-np.abs(f - np.round(f)))]
        n_strong = 0
        for j in order:
            if n_strong >= STRONG_CANDIDATES or timed_out() or (
                    node_limit is not None and nodes + 2 > node_limit):
                break
            if pc_cnt[0, j] and pc_cnt[1, j]:
                continue
            n_strong += 1
            for val in (0.0, 1.0):
                cbl, cbu = bl.copy(), bu.copy()
                cbl[j] = cbu[j] = val
                sv = qp.solve(cbl, cbu, x, y)
                nodes += 1
                pre[(j, val)] = sv
                d = abs(val - xb[j])
                if sv[0] in ("ok", "approx") and d > INT_TOL:
                    pc_sum[int(val), j] += max(0.0, sv[3] - lb) / d
                    pc_cnt[int(val), j] += 1
            a, b = pre[(j, 0.0)], pre[(j, 1.0)]
            if a[0] == "infeasible" or b[0] == "infeasible":
                return j  # one side closes at once
        known = pc_cnt > 0
        mean = np.array([pc_sum[k][known[k]].sum() / max(1, known[k].sum()) for k in (0, 1)])
        best, jbest = -1.0, cand[0]
        for j in cand:
            g = [pc_sum[k, j] / pc_cnt[k, j] if pc_cnt[k, j] else mean[k] for k in (0, 1)]
            sc = max(1e-6, g[0] * xb[j]) * max(1e-6, g[1] * (1.0 - xb[j]))
            if sc > best:
                best, jbest = sc, j
        return jbest

    def push(node, near):
        if inc_x is None:
            stack.append(node)
        else:
            heapq.heappush(heap, (node[0], next(counter), node))

    while stack or heap:
        if inc_x is not None and stack:
            for nd in stack:
                heapq.heappush(heap, (nd[0], next(counter), nd))
            stack.clear()
        if timed_out():
            limit_hit = "time"
            break
        if node_limit is not None and nodes >= node_limit:
            limit_hit = "node"
            break
        if stack:
            node = stack.pop()
        else:
            node = heapq.heappop(heap)[2]
        plb, depth, bl, bu, px, py, solved, how = node
        if plb >= inc_cost - tol():
            continue
        if solved is None:
            tl()
            kind, x, y, lb = qp.solve(bl, bu, px, py)
            nodes += 1
            if strong and how is not None and kind in ("ok", "approx"):
                jj, vv, dd, plb0 = how  # learn the pseudo-cost of the branching that made it
                pc_sum[int(vv), jj] += max(0.0, lb - plb0) / dd
                pc_cnt[int(vv), jj] += 1
        else:
            kind, x, y, lb = solved
        if kind == "infeasible":
            continue
        if kind in ("unbounded", "error"):
            if timed_out():
                heapq.heappush(heap, (plb, next(counter), node))
                limit_hit = "time"
                break
            # cannot bound this node: branch blindly on a free binary if possible
            free = np.flatnonzero(bl < bu)
            if free.size == 0:
                unresolved = min(unresolved, plb)
                notes.append(f"node QP {kind}")
                continue
            x = px
            lb = plb
        lb = max(lb, plb)
        if lb >= inc_cost - tol():
            continue
        free = np.flatnonzero(bl < bu)
        xb = x[binary] if x is not None else np.full(nbin, 0.5)
        frac = np.abs(xb - np.round(xb))
        cand = free[frac[free] > INT_TOL]
        if cand.size == 0:
            # relaxation integral: its fixed-binary QP closes the node
            xr = np.clip(np.round(xb), bl, bu)
            _, flb, fcost = try_incumbent(xr, x, y)
            if fcost <= lb + tol():
                continue  # fixed-binary optimum matches the node bound: node closed
            if free.size == 0:  # the fixed QP *is* this node, so flb bounds it
                unresolved = min(unresolved, max(lb, flb))
                continue
            cand = free
        if prio is not None:
            pmax = np.max(prio[cand])
            cand = cand[prio[cand] == pmax]
        pre = {}  # child (j, val) -> its solved QP, from strong branching
        if strong and cand.size > 1 and x is not None:
            j = choose(cand, xb, lb, bl, bu, x, y, pre)
        else:
            j = cand[np.argmax(frac[cand])] if cand.size > 1 else cand[0]
        near = 1.0 if xb[j] >= 0.5 else 0.0
        for val in ((1.0 - near), near):  # far first so near is popped first (DFS)
            cbl = bl.copy()
            cbu = bu.copy()
            cbl[j] = val
            cbu[j] = val
            sv = pre.get((j, val))
            if sv is not None and sv[0] == "infeasible":
                continue
            clb = max(lb, sv[3]) if sv is not None and sv[0] in ("ok", "approx") else lb
            d = abs(val - xb[j])
            how = (j, val, d, lb) if sv is None and d > INT_TOL else None
            push((clb, depth + 1, cbl, cbu, x, y, sv, how), val == near)

    open_lb = min([h[0] for h in heap] + [nd[0] for nd in stack], default=float("inf"))
    bound = min(open_lb, unresolved, inc_cost)
    elapsed = time.perf_counter() - t0
    info = f"{nodes} nodes, {elapsed * 1e3:.1f} ms"
    if qp.n_cert_unverified:
        notes.append(f"{qp.n_cert_unverified} node infeasibility certificates not verified")
    if notes:
        info += "; " + "; ".join(sorted(set(notes)))
    if limit_hit is not None:
        st = f"{limit_hit}_limit_" + ("incumbent" if inc_x is not None else "no_incumbent")
        return BnbOutcome(inc_x, inc_cost, st, nodes, bound, f"{limit_hit} limit reached; " + info)
    if inc_x is None:
        if np.isfinite(unresolved):
            return BnbOutcome(None, float("inf"), "error", nodes, bound,
                              "no feasible point found but some nodes unresolved; " + info)
        return BnbOutcome(None, float("inf"), "infeasible", nodes, float("inf"),
                          "all nodes infeasible; " + info)
    out = BnbOutcome(inc_x, inc_cost, "optimal", nodes, bound, info)
    if out.mip_gap > MAX_UNRESOLVED_GAP:
        # Some nodes could be neither solved accurately nor pruned (typically a huge big-M):
        # the incumbent is feasible but far from proven optimal, and can be wrong (big-M 1e8:
        # cost -13 against a true -15.5, tests/solvers/test_bnb_degenerate.py).  Do not claim it.
        return BnbOutcome(None, float("inf"), "error", nodes, bound,
                          f"unresolved gap {out.mip_gap:.2g} > {MAX_UNRESOLVED_GAP:g} (inaccurate "
                          f"node QPs; best feasible cost {inc_cost:.9g}, bound {bound:.9g}); "
                          + info)
    if out.mip_gap > REL_GAP:
        out.detail += f"; WARNING: unresolved gap {out.mip_gap:.2g} (inaccurate node QPs)"
    return out
