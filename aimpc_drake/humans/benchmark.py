"""Predicting people: how well do NV models predict the human NVs of the authors' logs?

Open loop, over every run: at every prediction origin t_k (every ``HumansParams.dt_s`` = 0.4 s
from the moment the human NV first moves, once a full observation window lies behind it and
the longest horizon ahead), each model sees the NV's and the ego's states up to t_k (sampled
every 0.4 s from the NV's ticks) and predicts the NV's position at t_k + h, h in
``HumansParams.horizons_s``; the error is prediction minus the logged position.

Models (:data:`MODELS`):

* ``cv``, ``ca``: constant speed; constant acceleration (stopping, never reversing).
* ``mpc_equal``: the NV's MPC (this project's model, :func:`~aimpc_drake.formulations.imputation.
  nv_mpc_first_input`, horizon T = 3, the keep-out ellipse around the ego) rolled forward in
  receding horizon with fixed equal weights (1/3, 1/3, 1/3) and v_ref = ``HumansParams.v_ref_m_s``.
* ``mpc_window``: the same MPC with the weights of the paper's window fit
  (:func:`~aimpc_drake.formulations.imputation.impute_weights`, r = 3) on the last 1.2 s; a
  window that is not fitted (degenerate, failed) keeps the previous estimate, as the online
  estimator does.
* ``mpc_receding``: the same with the receding-horizon fit
  (:func:`~aimpc_drake.formulations.imputation.impute_receding`).
* ``mpc_authors``: the same MPC with the authors' weights: their expt4 imputer
  (:func:`~aimpc_drake.humans.authors.authors_impute`, the last 6 log rows) gives (alpha_1,
  alpha_2); their planner used alpha_1 on the speed term and alpha_2 on acceleration, so the
  model gets (0, alpha_1, alpha_2) / 100.
* ``mpc_people``: the people model (``docs/humans.md``), chosen on expt1-4: the same MPC whose
  reference speed is the one the person shows, the NV's speed at the origin (imputed afresh at
  every origin), with the weights ``HumansParams.people_q`` and a keep-out of
  ``HumansParams.human_keepout_m`` (people accept gaps of about a car length).

The ego's future states in the roll-outs are the logged ones (the ego's planner knows its own
plan).  The roll-out solves the NV's MPC every 0.4 s from the predicted state, with the ego at
its logged state then, and applies the first command through the exact ZOH model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..formulations.imputation import (estimate_status, impute_receding, impute_weights,
                                       nv_mpc_first_input, RH_FLAG_M_S2)
from ..models import DiscreteModels
from ..params import HumansParams, NvMpcParams, VehicleParams
from .authors import R_ROWS, authors_impute
from .hil_log import TICK_S, HilLog

MODELS = ("cv", "ca", "mpc_equal", "mpc_window", "mpc_receding", "mpc_authors", "mpc_people")
EQUAL = np.full(3, 1.0 / 3.0)
NV_LANE = 1.0


def origin_ticks(log: HilLog, hp: HumansParams) -> tuple[np.ndarray, int]:
    """Tick indices of the prediction origins and the ticks per sample."""
    step = int(round(hp.dt_s / TICK_S))
    moving = np.flatnonzero(log.nv[:, 1] >= hp.v_move_m_s)
    if moving.size == 0:
        return np.zeros(0, dtype=int), step
    first = int(moving[0]) + hp.window * step
    last = log.t.size - 1 - int(round(max(hp.horizons_s) / TICK_S))
    return np.arange(first, last + 1, step, dtype=int), step


def rollout_mpc(x0, t0: float, alpha, steps: int, ego_path: np.ndarray | None, v_ref: float,
                s_ref0: float, vehicle: VehicleParams, dt: float, T: int,
                keepout: tuple[float, float] | None = None,
                models: DiscreteModels | None = None) -> np.ndarray:
    """The NV's MPC in receding horizon from x0 at t0 for ``steps`` steps: (steps + 1, 3).

    ``ego_path`` (steps, 5): the ego at t0 + j dt (None: no keep-out).  A step at which no side
    of the keep-out is feasible (the NV would soften it) is solved without it."""
    m = models or DiscreteModels.build(vehicle, dt)
    x = np.asarray(x0, dtype=float).copy()
    out = [x.copy()]
    for j in range(steps):
        t = t0 + j * dt
        ego = None if ego_path is None else ego_path[j]
        u = nv_mpc_first_input(x, t, alpha, vehicle, dt, T, v_ref, s_ref0, ego,
                               keepout=keepout, nv_lane=NV_LANE)
        if not math.isfinite(u):
            u = nv_mpc_first_input(x, t, alpha, vehicle, dt, T, v_ref, s_ref0, None)
        x = m.Ad_nv @ x + m.Bd_nv[:, 0] * u
        out.append(x.copy())
    return np.array(out)


def _cv(x, h):
    return x[0] + x[1] * h


def _ca(x, h):
    s, v, a = x
    if a < 0 and v + a * h < 0:
        return s - v * v / (2 * a) if v > 0 else s
    return s + v * h + 0.5 * a * h * h


@dataclass
class _RunState:
    """What the adaptive models carry from one origin to the next within a run."""

    window: np.ndarray = field(default_factory=lambda: EQUAL.copy())
    receding: np.ndarray = field(default_factory=lambda: EQUAL.copy())
    window_status: list = field(default_factory=list)
    receding_status: list = field(default_factory=list)
    people_vref: list = field(default_factory=list)
    pairs: list = field(default_factory=list)  # (authors' alpha (2,), window fit's alpha (3,))


def authors_rows_nv(log: HilLog) -> np.ndarray:
    """The NV rows ``[s, v, |a|]`` as the authors' imputer read them (every log row).  expt1 did
    not log the NV's acceleration: there each row gets |a| of its latest tick."""
    if log.layout.nv_fields == "sval":
        return log.group(2)[:, :3]
    g = log.group(2)
    tick = np.clip(np.searchsorted(log.tick_rows, np.arange(log.rows.shape[0]), "right") - 1,
                   0, None)
    return np.column_stack([g[:, 0], g[:, 1], np.abs(log.nv[tick, 2])])


def predict_run(log: HilLog, models=MODELS, hp: HumansParams = HumansParams(),
                vehicle: VehicleParams = VehicleParams()) -> dict:
    """Predictions of every model at every origin of one run.

    Returns {"origins": n, "err": {model: (n, H) errors [m]}, "window_status": [...],
    "receding_status": [...], "people_vref": [...]}."""
    ticks, step = origin_ticks(log, hp)
    T = NvMpcParams().T
    dt, r = hp.dt_s, hp.window
    hsteps = [int(round(h / dt)) for h in hp.horizons_s]
    hticks = [int(round(h / TICK_S)) for h in hp.horizons_s]
    nmax = max(hsteps)
    st = _RunState()
    dm = DiscreteModels.build(vehicle, dt)
    err = {m: np.full((ticks.size, len(hsteps)), np.nan) for m in models}
    ego_auth = log.group(0)
    nv_auth = authors_rows_nv(log)
    for i, k in enumerate(ticks):
        idx = k - step * np.arange(r, -1, -1)
        X, t, E = log.nv[idx], log.t[idx], log.ego[idx]
        x0, t0 = log.nv[k], float(log.t[k])
        truth = np.array([log.nv[k + hk, 0] for hk in hticks])
        fut = k + step * np.arange(nmax)
        ego_path = log.ego[fut]
        s_ref0 = float(X[0, 0] - hp.v_ref_m_s * t[0])

        def mpc(alpha, v_ref=hp.v_ref_m_s, sref=s_ref0, keepout=None):
            xs = rollout_mpc(x0, t0, alpha, nmax, ego_path, v_ref, sref, vehicle, dt, T,
                             keepout, dm)
            return xs[hsteps, 0]

        pred: dict[str, np.ndarray] = {}
        if "cv" in models:
            pred["cv"] = np.array([_cv(x0, h) for h in hp.horizons_s])
        if "ca" in models:
            pred["ca"] = np.array([_ca(x0, h) for h in hp.horizons_s])
        if "mpc_equal" in models:
            pred["mpc_equal"] = mpc(EQUAL)
        if "mpc_window" in models:
            res = impute_weights(X, t, vehicle, dt, hp.v_ref_m_s, s_ref0, E)
            if res.status == "ok":
                st.window = res.alpha
            st.window_status.append(estimate_status(res.status, res.high_residual))
            window_fit = res
            pred["mpc_window"] = mpc(st.window)
        if "mpc_receding" in models:
            rh = impute_receding(X, t, vehicle, dt, hp.v_ref_m_s, s_ref0, E, T=T,
                                 grid=hp.receding_grid)
            if rh.status == "ok":
                st.receding = rh.alpha
            st.receding_status.append(estimate_status(rh.status, rh.rms_u > RH_FLAG_M_S2)
                                      if rh.status != "failed" else "KEPT_SOLVER_FAILED")
            pred["mpc_receding"] = mpc(st.receding)
        if "mpc_authors" in models:
            row = int(log.tick_rows[k])
            sl = slice(max(0, row - R_ROWS + 1), row + 1)
            fit = authors_impute(nv_auth[sl], ego_auth[sl])
            if "mpc_window" in models and fit.unique and window_fit.status == "ok":
                st.pairs.append((fit.alpha.tolist(), window_fit.alpha.tolist()))
            a = np.array([0.0, fit.alpha[0], fit.alpha[1]]) / 100.0
            pred["mpc_authors"] = mpc(a if a.sum() > 0 else EQUAL)
        if "mpc_people" in models:
            v_ref = float(max(0.0, x0[1]))
            st.people_vref.append(v_ref)
            pred["mpc_people"] = mpc(np.asarray(hp.people_q), v_ref,
                                     float(x0[0] - v_ref * t0),
                                     (hp.human_keepout_m, NvMpcParams().ellipse_b_lanes))
        for m_, p in pred.items():
            err[m_][i] = p - truth
    return {"origins": int(ticks.size), "err": err, "window_status": st.window_status,
            "receding_status": st.receding_status, "people_vref": st.people_vref,
            "alpha_pairs": st.pairs}
