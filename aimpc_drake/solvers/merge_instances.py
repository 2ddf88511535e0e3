"""Random K-NV instances of the joint MIQP and an exhaustive enumeration of its binaries.

``random_update(rng, miqp)`` draws one closed-loop-like state: the ego on the ramp (sometimes
already steering into the main lane), the target-lane NVs listed leader first around it at
random gaps (sometimes closer than L + gap), left-lane NVs anywhere, random speeds,
accelerations and imputed weights.  ``enumerate_optimum(miqp, update)`` fixes every binary
assignment the program's binary-only rows allow (single-switch lane commands, monotone rho,
beta_j <= mu, forced bounds) and solves each remaining QP with Clarabel: the MIQP's optimum by
brute force, independent of any branch-and-bound.  ``rollout(miqp, rng, steps)`` gives the
update inputs of a closed-loop-like episode.  The solver tests check the structured
branch-and-bound against the enumeration on these; ``analysis/k_scaling.py`` times it on them.
"""

import itertools

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from aimpc_drake.solvers import extract, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb


def random_state(rng, miqp, t0=None):
    """Keyword arguments of ``miqp.update`` for one random closed-loop-like state."""
    veh, K = miqp.vehicle, miqp.K
    t0 = float(rng.uniform(0.0, 4.0)) if t0 is None else t0
    merging = rng.uniform() < 0.3
    x_ego = np.array([rng.uniform(0.0, 60.0), rng.uniform(9.0, 18.0), rng.uniform(-1.0, 1.5),
                      rng.uniform(0.1, 0.7) if merging else 0.0,
                      rng.uniform(0.0, 0.6) if merging else 0.0])
    X = np.empty((K, 3))
    pos = {}
    for i in range(K):
        lane = miqp.nv_lanes[i]
        lead = miqp.nv_leaders[i]
        if lead < 0:
            s = x_ego[0] + rng.uniform(-15.0, 35.0)
        else:
            close = rng.uniform() < 0.15
            gap = rng.uniform(veh.length_m + 0.5, miqp.d_nv) if close else (
                miqp.d_nv + rng.uniform(0.0, 15.0))
            s = X[lead, 0] - gap
        X[i] = (s, rng.uniform(8.0, 16.0), rng.uniform(-1.0, 1.0))
        pos[i] = lane
    alpha = rng.dirichlet(np.ones(3), size=K)
    alpha[rng.uniform(size=(K, 3)) < 0.15] = 0.0
    alpha[alpha.sum(axis=1) == 0] = 1 / 3
    nv_s_ref0 = X[:, 0] - miqp.nv_v_refs * t0 + rng.uniform(-3.0, 3.0, K)
    return dict(t0=t0, x_ego=x_ego, x_nv=X, ul_applied=int(x_ego[3] > 0), alpha=alpha,
                ego_s_ref0=float(x_ego[0] - miqp.p.v_ref_m_s * t0), nv_s_ref0=nv_s_ref0)


def _initial_merge(rng, m):
    veh = m.vehicle
    x_ego = np.array([rng.uniform(0.0, 10.0), rng.uniform(10.0, 16.0), 0.0, 0.0, 0.0])
    X = np.empty((m.K, 3))
    for i in range(m.K):
        lead = m.nv_leaders[i]
        if lead < 0:
            s = x_ego[0] + (rng.uniform(-5.0, 30.0) if m.nv_lanes[i] == 1
                            else rng.uniform(-20.0, 20.0))
        else:
            s = X[lead, 0] - (m.d_nv + rng.uniform(0.0, 12.0))
        X[i] = (s, rng.uniform(10.0, 16.0), 0.0)
    alpha = rng.dirichlet(np.ones(3), size=m.K)
    return x_ego, X, alpha, veh


def rollout(m, rng, steps=20, nv_noise=0.3):
    """The update inputs of one closed-loop-like episode (list of dicts, JSON-ready): a
    receding-horizon rollout of the MIQP ``m`` from a random merge situation (the ego on the
    ramp, target-lane NVs leader first at gaps of L + gap + 0..12 m around it, left-lane NVs
    anywhere, true weights on the simplex), in which the ego applies its plan's first command
    and every NV its own planned first command plus N(0, nv_noise^2) m/s^2, clipped to its
    admissible range; a step without a plan brakes the ego and lets the NVs cruise."""
    x_ego, X, alpha, veh = _initial_merge(rng, m)
    s_ref0, nv_ref0 = float(x_ego[0]), X[:, 0].copy()
    handler = StructuredMergeBnb(m)
    Ad, Bd, Adn, Bdn = m.models.Ad, m.models.Bd, m.models.Ad_nv, m.models.Bd_nv[:, 0]
    ul, out = 0, []
    for k in range(steps):
        t = k * m.dt
        inst = dict(t0=t, x_ego=x_ego.tolist(), x_nv=X.tolist(), ul_applied=ul,
                    alpha=alpha.tolist(), ego_s_ref0=s_ref0, nv_s_ref0=nv_ref0.tolist())
        out.append(inst)
        upd = m.update(**{k_: (np.array(v) if isinstance(v, list) else v)
                          for k_, v in inst.items()})
        res = solve(m.prog, backend="bnb", structured=handler.bound(upd))
        if res.is_success():
            plan = m.unpack(res.get_x_val(), t)
            u_e = plan.ego_inputs[0]
            u_n = plan.nv_inputs[:, 0] + rng.normal(0.0, nv_noise, m.K)
        else:
            u_e = np.array([-2.0, ul])
            u_n = np.zeros(m.K)
        u_n = np.array([np.clip(u, veh.u_min_m_s2, veh.u_max(v)) for u, v in zip(u_n, X[:, 1])])
        x_ego = Ad @ x_ego + Bd @ u_e
        x_ego[1] = max(x_ego[1], 0.0)
        X = X @ Adn.T + u_n[:, None] * Bdn
        X[:, 1] = np.maximum(X[:, 1], 0.0)
        ul = int(round(u_e[1]))
    return out


class FixedBinaryQp:
    """The program's matrix form as a continuous QP whose binaries are fixed by bounds."""

    def __init__(self, data):
        self.data = data
        p = MathematicalProgram()
        x = p.NewContinuousVariables(data.n, "x")
        p.AddQuadraticCost(data.P.toarray(), data.q, data.c, x, is_convex=True)
        fin = np.isfinite(data.l) | np.isfinite(data.u)
        p.AddLinearConstraint(data.A.toarray()[fin], data.l[fin], data.u[fin], x)
        self.box = p.AddBoundingBoxConstraint(data.xl, data.xu, x)
        self.prog = p
        self.solver = ClarabelSolver()

    def cost(self, bits):
        xl, xu = self.data.xl.copy(), self.data.xu.copy()
        xl[self.data.binary] = xu[self.data.binary] = bits
        self.box.evaluator().set_bounds(xl, xu)
        r = self.solver.Solve(self.prog)
        return r.get_optimal_cost() if r.is_success() else np.inf


def assignments(miqp, data, ul_applied):
    """All binary assignments allowed by the rows that involve binaries only."""
    N, sl = miqp.N, miqp._slices
    lb, ub = data.xl[data.binary], data.xu[data.binary]
    pos = {j: i for i, j in enumerate(data.binary)}

    def idx(name):
        return np.array([pos[j] for j in range(sl[name].start, sl[name].stop)], dtype=int)

    i_ul, i_mu, i_rho = idx("ul"), idx("mu"), idx("rho")
    i_beta = [idx(f"beta{j}") for j in range(miqp.K1)]
    uls = [np.where(np.arange(N) >= j, 1 - ul_applied, ul_applied) for j in range(N + 1)]
    rhos = [(np.arange(N) >= r).astype(int) for r in range(N + 1)]
    for ul in uls:
        for rho in rhos:
            for mu in itertools.product((0, 1), repeat=N):
                mu = np.array(mu)
                base = np.zeros(data.binary.size)
                base[i_ul], base[i_mu], base[i_rho] = ul, mu, rho
                if not (np.all(base[i_ul] >= lb[i_ul]) and np.all(base[i_ul] <= ub[i_ul])
                        and np.all(mu >= lb[i_mu]) and np.all(mu <= ub[i_mu])
                        and np.all(rho >= lb[i_rho]) and np.all(rho <= ub[i_rho])):
                    continue
                free = np.flatnonzero(mu)
                sides = list(itertools.product((0, 1), repeat=free.size))
                for betas in itertools.product(sides, repeat=miqp.K1):
                    bits = base.copy()
                    for ib, b in zip(i_beta, betas):
                        bits[ib[free]] = b
                    if np.all(bits >= lb) and np.all(bits <= ub):
                        yield bits


def enumerated_min(data, bit_assignments):
    """(smallest cost or inf, number of assignments) over the given binary assignments of the
    extracted program ``data`` (each a QP with the binaries fixed)."""
    qp = FixedBinaryQp(data)
    best, count = np.inf, 0
    for bits in bit_assignments:
        best = min(best, qp.cost(bits))
        count += 1
    return best, count


def enumerate_optimum(miqp, ul_applied):
    """(optimal cost or inf, number of assignments) of the program as currently updated."""
    data = extract(miqp.prog)
    return enumerated_min(data, assignments(miqp, data, ul_applied))
