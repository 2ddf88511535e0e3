"""The contingency method's pure rules: the belief over the NV hypotheses and the shifted-plan
rung of the fallback ladder for the contingency program (no Simulator, no LeafSystem; the ego
controller keeps the residual window in its Context and calls these).

**Belief.**  At every step each hypothesis h predicted the target NV's acceleration one step
ahead (the rational branch: its solved plan's NV state at k = 1; the fixed hypotheses: their
trajectory at k = 1).  The residual r_h = a_observed - a_predicted of the last
``ContingencyParams.window`` steps gives the Gaussian log-likelihood
log L_h = -sum r_h^2 / (2 sigma^2) (``sigma_a_m_s2``: observation noise plus the model error of
a right hypothesis), and

    p(h) = p_min + (1 - H p_min) prior(h) L_h / sum_j prior(j) L_j,

so every hypothesis keeps at least ``p_min`` (none is ever ruled out, the branches stay
planned for) and p sums to 1.  A window that is empty (the first step, after the target NV
changed, or with no valid observation) gives the prior mixed with the floor the same way.
``belief: fixed`` uses the prior at every step.
"""

from __future__ import annotations

import numpy as np

from ..formulations.contingency import H, ContingencyMiqp, ContingencyUpdate
from ..formulations.joint_miqp import Plan
from ..params import ContingencyParams


def belief_from_residuals(residuals, params: ContingencyParams) -> np.ndarray:
    """p(h) (H,) from the one-step acceleration residuals ``residuals`` (W, H) [m/s^2] (the
    module docstring's rule; rows with a non-finite entry are skipped)."""
    prior = np.asarray(params.prior, float)
    R = np.asarray(residuals, float).reshape(-1, H)
    R = R[np.all(np.isfinite(R), axis=1)][-params.window:] if params.belief == "data" \
        else R[:0]
    with np.errstate(divide="ignore"):
        logp = np.log(prior) - 0.5 * np.sum((R / params.sigma_a_m_s2) ** 2, axis=0)
    if not np.any(np.isfinite(logp)):
        logp = np.zeros(H)
    w = np.exp(logp - np.max(logp))
    w /= w.sum()
    return params.p_min + (1.0 - H * params.p_min) * w


def one_step_predictions(update: ContingencyUpdate, branch_plans) -> np.ndarray:
    """Each hypothesis's prediction of the target NV's acceleration at the next step (H,)
    [m/s^2]: the fixed ones' trajectory, the rational branch's plan (NaN without one)."""
    out = np.full(H, np.nan)
    if update is None or update.target < 0:
        return out
    for h in range(H):
        if np.all(np.isfinite(update.nv_traj[h])):
            out[h] = update.nv_traj[h][1, 2]
        elif branch_plans is not None:
            out[h] = np.asarray(branch_plans[h].nv_states, float)[update.target, 1, 2]
    return out


def shifted_plan(cm: ContingencyMiqp, prev: Plan | None, update: ContingencyUpdate,
                 x_ego, x_nv) -> Plan | None:
    """Rung 1 of the ladder for the contingency program, the rule of
    :func:`policy.fallback.shifted_plan` applied to every branch: its previous plan's inputs
    shifted one step (a fixed hypothesis's NV on this step's trajectory) and re-simulated from
    the measured states; returned only if every constraint of the (already updated) composite
    program holds to 1e-6."""
    if prev is None or update is None or not (np.all(np.isfinite(x_ego))
                                              and np.all(np.isfinite(x_nv))):
        return None
    X = np.asarray(x_nv, float).reshape(cm.K, 3)
    xs = []
    for h, b in enumerate(cm.branches):
        x = b.shifted_guess(b.unpack(cm.branch_x(prev.x, h), prev.t0))
        un = np.array(x[b._slices["un"]]).reshape(b.K, b.N)
        if np.all(np.isfinite(update.nv_u[h])):
            un[update.target] = update.nv_u[h]
        N = b.N
        ua, ul = x[b._slices["ua"]], np.round(x[b._slices["ul"]])
        xe = np.empty((N + 1, 5))
        xe[0] = x_ego
        for k in range(N):
            xe[k + 1] = b.models.Ad @ xe[k] + b.models.Bd @ np.array([ua[k], ul[k]])
        xn = np.empty((b.K, N + 1, 3))
        xn[:, 0] = X
        for k in range(N):
            xn[:, k + 1] = xn[:, k] @ b.models.Ad_nv.T + un[:, k, None] * b.models.Bd_nv[:, 0]
        x[b._slices["xe"]] = xe.T.reshape(-1)
        x[b._slices["un"]] = un.reshape(-1)
        b.set_nv_states(x, xn)
        xs.append(x)
    x = cm.compose(xs)
    prog = cm.prog
    if not prog.CheckSatisfied(prog.GetAllConstraints(), x, 1e-6):
        return None
    return cm.unpack(x, prev.t0 + cm.dt)
