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
* **change alarms** (:func:`change_alarms`): the estimator's ``CHANGE_DETECTED`` steps, before
  and after the switch; on an NV that never switches every alarm is a false alarm;
* **prediction error around the switch** (:func:`prediction_error_around`): the MIQP plans'
  NV position error at +1.2 s for the plans made from ``AROUND_S[0]`` before to ``AROUND_S[1]``
  after the switch (the plans whose prediction spans the change and the adaptation).
"""

from __future__ import annotations

import numpy as np

from .metrics import nv_prediction_error

TRACK_TOL = 0.1           # max |alpha - q_new| at which the estimate has caught the new nature
AROUND_S = (1.2, 2.4)     # [s] plans made from 1.2 s before to 2.4 s after the switch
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


def tracking_delay(alpha_t: np.ndarray, alpha: np.ndarray, t_switch: float,
                   q_after, tol: float = TRACK_TOL) -> float | None:
    """[s] from ``t_switch`` to the first logged estimate at or after it within ``tol`` (max
    norm) of ``q_after``; None if none is."""
    alpha_t = np.asarray(alpha_t, float)
    err = np.max(np.abs(np.asarray(alpha, float).reshape(-1, 3) - np.asarray(q_after, float)),
                 axis=1)
    hit = np.flatnonzero((alpha_t >= t_switch - 1e-9) & (err <= tol))
    return None if hit.size == 0 else float(alpha_t[hit[0]] - t_switch)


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
                  status_t, status, steps, t, nv, dt: float, k_form: bool) -> dict:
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
