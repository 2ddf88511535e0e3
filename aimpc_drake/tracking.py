"""Measures of how an estimate follows an NV that changes its nature (``NvSwitch``).

All are functions of a run's logs (pure, no Drake):

* **switch record** (:func:`switch_record`): whether and when the NV switched (the driver's
  ``nv_nature`` log, so an event trigger's time is the time it fired) and its nature before and
  after: weights, reference speed, driver model;
* **tracking delay** (:func:`tracking_delay`): from the switch to the estimator update that
  made the first estimate within ``TRACK_TOL`` (max norm) of the new weights; ``None`` if it
  never gets there in the run (or the NV has no weights after the switch).  The MIQP uses an
  estimate one period after it is made (Drake's simultaneous updates: the controller at t_k
  reads the estimator's state before its update at t_k), as it reads oracle-tracking's weights:
  the logged alpha at t_k was made at t_k - dt, and oracle-tracking's delay is 0;
* **delay to the equivalent set** (:func:`equivalent_delay`): the same, to within ``TRACK_TOL``
  of the set of weights that give the NV the same plans as its new weights over the new
  nature's last ``EQUIV_STEPS`` steps (``imputation.equivalent_weights``: where the NV's
  command is set by a bound, many weights plan alike, and no window can tell them apart).
  The true weights are in the set, so this delay is never longer than the tracking delay;
  before the first step of the new nature is observed, or where the model explains none of
  its steps (the NV softened its keep-out), the set is the new weights alone;
* **identification delay** (:func:`identification_delay`): from the switch to the first
  sampling instant by which the commands observed since the switch single the new weights out:
  every weight of a simplex grid (step 1/``IDENT_GRID``) whose model commands reproduce all of
  them (to ``EQUIV_U_TOL``) is within ``TRACK_TOL`` of the new weights.  It uses what no
  estimator has (the switch instant, every command since), so no estimator that reads the
  commands alone can be sure of the new weights sooner: before it, weights more than
  ``TRACK_TOL`` away explain the data as exactly;
* **change alarms** (:func:`change_alarms`): the estimator's ``CHANGE_DETECTED`` steps, before
  and after the switch; on an NV that never switches every alarm is a false alarm;
* **prediction error around the switch** (:func:`prediction_error_around`): the MIQP plans'
  NV position error at +1.2 s for the plans made from ``AROUND_S[0]`` before to ``AROUND_S[1]``
  after the switch (the plans whose prediction spans the change and the adaptation).
"""

from __future__ import annotations

import numpy as np

from .formulations.imputation import (EQUIV_U_TOL, EquivalentWeights, equivalent_step,
                                      nv_mpc_first_input_map, observed_command, simplex_grid)
from .metrics import nv_prediction_error

TRACK_TOL = 0.1           # max |alpha - q_new| at which the estimate has caught the new nature
AROUND_S = (1.2, 2.4)     # [s] plans made from 1.2 s before to 2.4 s after the switch
#: steps of the new nature (the newest ones, up to this many: the paper's window r) over which
#: the equivalent set is formed
EQUIV_STEPS = 3
#: grid of the identification delay: step 1/20 = 0.05, half of TRACK_TOL
IDENT_GRID = 20
CHANGE_CODE = 6           # estimator_status code CHANGE_DETECTED (systems.estimator)


def switch_time(nature: np.ndarray) -> float | None:
    """The switch time [s] from a driver's ``nv_nature`` log (rows [q (3), v_ref, switched,
    t_switch]), or None if it did not switch."""
    nature = np.asarray(nature, float).reshape(-1, 6)
    done = np.flatnonzero(nature[:, 4] > 0.5)
    return None if done.size == 0 else float(nature[done[0], 5])


def switch_record(scenario, i: int, nature: np.ndarray | None) -> dict | None:
    """NV ``i``'s switch as the run's JSON shows it, or None if it has none configured."""
    spec = scenario.nvs[i]
    sw = spec.switch
    if sw is None:
        return None
    model = scenario.nv_driver.model if scenario.n_nv == 1 else "qcqp"
    v_ref = scenario.nvs[i].v_ref
    after_model = sw.model or model
    before = {"model": model, "q": list(spec.q) if model == "qcqp" else None,
              "v_ref_m_s": v_ref}
    after = {"model": after_model,
             "q": (list(sw.q or spec.q) if after_model == "qcqp" else None),
             "v_ref_m_s": v_ref if sw.v_ref_m_s is None else float(sw.v_ref_m_s)}
    if sw.nv_driver:
        after["nv_driver"] = dict(sw.nv_driver)
    t_sw = None if nature is None else switch_time(nature)
    return {"nv": i + 1, "trigger": sw.trigger,
            **({"time_s_configured": sw.time_s} if sw.trigger == "time" else {}),
            **({"gap_m": sw.gap_m} if sw.trigger == "gap_below" else {}),
            "switched": t_sw is not None, "time_s": t_sw, "before": before, "after": after}


def true_weights(t: np.ndarray, q_before, q_after, t_switch: float | None) -> np.ndarray:
    """(n, 3) the NV's true weights at times ``t`` (``q_after`` from ``t_switch`` on)."""
    t = np.asarray(t, float)
    out = np.tile(np.asarray(q_before, float), (len(t), 1))
    if t_switch is not None and q_after is not None:
        out[t >= t_switch - 1e-9] = np.asarray(q_after, float)
    return out


def sample(t: np.ndarray, nv: np.ndarray, ego: np.ndarray, dt: float):
    """(times, NV states, ego states) of a dense log at the sampling instants k dt."""
    t = np.asarray(t, float)
    ks = np.arange(int(np.floor(t[-1] / dt + 1e-9)) + 1) * dt
    idx = np.array([int(np.argmin(np.abs(t - tk))) for tk in ks])
    return t[idx], np.asarray(nv, float)[idx], np.asarray(ego, float)[idx]


def tracking_delay(alpha_t: np.ndarray, alpha: np.ndarray, t_switch: float,
                   q_after, tol: float = TRACK_TOL) -> float | None:
    """[s] from ``t_switch`` to the first logged estimate at or after it within ``tol`` (max
    norm) of ``q_after``; None if none is."""
    alpha_t = np.asarray(alpha_t, float)
    err = np.max(np.abs(np.asarray(alpha, float).reshape(-1, 3) - np.asarray(q_after, float)),
                 axis=1)
    hit = np.flatnonzero((alpha_t >= t_switch - 1e-9) & (err <= tol))
    return None if hit.size == 0 else float(alpha_t[hit[0]] - t_switch)


def equivalent_sets(scenario, nv_index: int, obs_t: np.ndarray, nv_obs: np.ndarray,
                    ego_obs: np.ndarray, t_switch: float, q_after,
                    until: float | None = None) -> list[tuple[float, object]]:
    """[(m, EquivalentWeights)] for each sampling instant m after the switch (up to ``until``):
    the weights equivalent to ``q_after`` over the new nature's steps observed by m (the last
    ``EQUIV_STEPS`` steps j with t_switch <= t_j, t_j + dt <= m), on the receding fit's model
    of NV ``nv_index`` (``scenario.nv_mpc``, its reference speed and lane).  The NV's reference
    position is fixed by its first observation, as the estimator fixes it."""
    dt = scenario.dt_s
    spec = scenario.nvs[nv_index]
    keepout = (scenario.nv_mpc.ellipse_a_m, scenario.nv_mpc.ellipse_b_lanes)
    obs_t = np.asarray(obs_t, float)
    s_ref0 = float(nv_obs[0, 0] - spec.v_ref * obs_t[0])
    rows: dict[int, tuple | None] = {}
    out = []
    for k in range(1, len(obs_t)):
        m = obs_t[k]
        if m < t_switch + dt - 1e-9:
            continue
        if until is not None and m > until + 1e-9:
            break
        js = [j for j in range(k) if obs_t[j] >= t_switch - 1e-9][-EQUIV_STEPS:]
        for j in js:
            if j not in rows:
                u = observed_command(nv_obs[j], nv_obs[j + 1], scenario.vehicle, dt)
                rows[j] = equivalent_step(nv_obs[j], obs_t[j], q_after, u, scenario.vehicle,
                                          dt, scenario.nv_mpc.T, spec.v_ref, s_ref0,
                                          ego_obs[j], keepout=keepout, nv_lane=spec.lane)
        used = [rows[j] for j in js if rows[j] is not None]
        out.append((float(m), EquivalentWeights(tuple(r[:2] for r in used), len(used),
                                                len(js) - len(used),
                                                sum(bool(r[2]) for r in used))))
    return out


def equivalent_delay(alpha_t: np.ndarray, alpha: np.ndarray, t_switch: float, q_after,
                     sets: list, tol: float = TRACK_TOL) -> float | None:
    """[s] from ``t_switch`` to the first estimate (made at ``alpha_t``) within ``tol`` (max
    norm) of the new weights or of the equivalent set of its instant (``equivalent_sets``);
    None if none is."""
    by_t = {round(m / 1e-6): S for m, S in sets}
    a = np.asarray(alpha, float).reshape(-1, 3)
    for tk, ak in zip(np.asarray(alpha_t, float), a):
        if tk < t_switch - 1e-9:
            continue
        if np.max(np.abs(ak - np.asarray(q_after, float))) <= tol:
            return float(tk - t_switch)
        S = by_t.get(round(tk / 1e-6))
        if S is not None and S.steps and S.distance(ak) <= tol + 1e-9:
            return float(tk - t_switch)
    return None


def identification_delay(scenario, nv_index: int, obs_t: np.ndarray, nv_obs: np.ndarray,
                         ego_obs: np.ndarray, t_switch: float, q_after,
                         until: float | None = None, tol: float = TRACK_TOL) -> dict:
    """When the commands since the switch identify the new weights (module docstring).

    Steps j with t_switch <= t_j (observed command u_j from t_j to t_j + dt) count if the
    receding fit's model with ``q_after`` (its softened keep-out included) reproduces u_j to
    ``EQUIV_U_TOL``; the candidates are the grid points and ``q_after``.  At each sampling
    instant m (m <= ``until``) the consistent set is the candidates that reproduce every
    counted step with t_j + dt <= m.  Returns ``delay_s`` (m - t_switch at the first m whose
    consistent set lies within ``tol`` of ``q_after``, max norm; None if none by ``until`` or
    the end of the log), ``steps`` and ``counted`` (post-switch steps seen / explained by the
    model), and ``radius`` (per instant: the largest distance of a consistent weight from
    ``q_after``)."""
    dt = scenario.dt_s
    spec = scenario.nvs[nv_index]
    keepout = (scenario.nv_mpc.ellipse_a_m, scenario.nv_mpc.ellipse_b_lanes)
    obs_t = np.asarray(obs_t, float)
    s_ref0 = float(nv_obs[0, 0] - spec.v_ref * obs_t[0])
    q = np.asarray(q_after, float) / np.sum(q_after)
    cand = np.vstack([simplex_grid(IDENT_GRID), q])
    dist = np.max(np.abs(cand - q), axis=1)
    ok = np.ones(len(cand), bool)
    out = {"delay_s": None, "steps": 0, "counted": 0, "radius": []}
    for k in range(1, len(obs_t)):
        m, j = obs_t[k], k - 1
        if obs_t[j] < t_switch - 1e-9:
            continue
        if until is not None and m > until + 1e-9:
            break
        out["steps"] += 1
        u = observed_command(nv_obs[j], nv_obs[j + 1], scenario.vehicle, dt)
        u_of = nv_mpc_first_input_map(nv_obs[j], obs_t[j], scenario.vehicle, dt,
                                      scenario.nv_mpc.T, spec.v_ref, s_ref0, ego_obs[j],
                                      keepout=keepout, nv_lane=spec.lane, soft_keepout=True,
                                      slack_weight=scenario.nv_mpc.ego_slack_weight)
        if abs(u_of(q) - u) <= EQUIV_U_TOL:   # NaN: not counted
            out["counted"] += 1
            for i in np.flatnonzero(ok):
                ok[i] = abs(u_of(cand[i]) - u) <= EQUIV_U_TOL
        r = float(dist[ok].max())
        out["radius"].append(round(r, 4))
        if out["delay_s"] is None and out["counted"] and r <= tol + 1e-9:
            out["delay_s"] = float(m - t_switch)
            break
    return out


def change_alarms(status_t: np.ndarray, status: np.ndarray,
                  t_switch: float | None) -> dict:
    """CHANGE_DETECTED counts of an estimator's status log: steps, alarms, alarms before the
    switch (false: nothing had changed) and the first alarm at or after it."""
    status = np.asarray(status, float)
    codes = status[:, 0] if len(status) else np.zeros(0)
    when = np.asarray(status_t, float)[codes == CHANGE_CODE]
    out = {"steps": int(len(codes)), "alarms": int(when.size)}
    if t_switch is None:
        out["false_alarms"] = int(when.size)
    else:
        out["false_alarms"] = int(np.sum(when < t_switch - 1e-9))
        after = when[when >= t_switch - 1e-9]
        out["first_alarm_delay_s"] = None if after.size == 0 else float(after[0] - t_switch)
    return out


def prediction_error_around(steps, t: np.ndarray, nv: np.ndarray, dt: float,
                            t_switch: float, nv_index: int | None = None) -> dict:
    """The +1.2 s NV position prediction error (stats as ``metrics.nv_prediction_error``) of
    the plans made in [t_switch - AROUND_S[0], t_switch + AROUND_S[1]]."""
    lo, hi = t_switch - AROUND_S[0] - 1e-9, t_switch + AROUND_S[1] + 1e-9
    near = [s for s in steps if lo <= s.t <= hi]
    return nv_prediction_error(near, t, nv, dt, horizons_s=(1.2,), nv_index=nv_index)["1.2"]


def tracking_json(scenario, method: str, nv_index: int, nature_log, alpha_t, alpha,
                  status_t, status, steps, t, nv, dt: float, k_form: bool,
                  ego: np.ndarray | None = None) -> dict:
    """One NV's ``tracking`` entry of the run's JSON: its switch, the estimate's delay and
    alarms (aiMPC), the prediction error around the switch."""
    rec = switch_record(scenario, nv_index, None if nature_log is None else nature_log)
    # Logged at t_k: what the update at t_{k-1} made (see the module docstring).
    made_t = np.asarray(alpha_t, float) - dt
    status_made_t = np.asarray(status_t, float) - dt
    t_sw = None if rec is None else rec["time_s"]
    out: dict = {"nv": nv_index + 1, "switch": rec}
    q_after = None if rec is None else rec["after"]["q"]
    if len(alpha) and t_sw is not None and q_after is not None:
        out["tracking_delay_s"] = tracking_delay(made_t, alpha, t_sw, q_after)
        if ego is not None:
            ot, nv_obs, ego_obs = sample(t, nv, ego, dt)
            sets = equivalent_sets(scenario, nv_index, ot, nv_obs, ego_obs, t_sw, q_after)
            out["tracking_delay_equivalent_s"] = equivalent_delay(made_t, alpha, t_sw, q_after,
                                                                  sets)
    if method == "aimpc" and len(status):
        out["change_alarms"] = change_alarms(status_made_t, status, t_sw)
        out["window_samples"] = [None if not np.isfinite(x) else int(x) for x in status[:, 1]]
    if t_sw is not None:
        out["prediction_error_1.2s_around_switch"] = prediction_error_around(
            steps, t, nv, dt, t_sw, nv_index if k_form else None)
    if nature_log is not None and len(nature_log):
        out["true_weights"] = [[None if not np.isfinite(x) else float(x) for x in row[:3]]
                               for row in np.asarray(nature_log, float)]
    return out
