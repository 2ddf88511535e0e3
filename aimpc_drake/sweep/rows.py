"""One row per scenario x method: the scenario's full parameters, the run's metrics, provenance.

Every field of :class:`~aimpc_drake.metrics.Metrics` becomes a column, so a measure another module
adds to the metrics appears in the sweep without a change here.  Two surrogate safety measures
are computed here from the dense log while the metrics have none of that name:

* ``min_time_headway_s``: the smallest bumper gap divided by the follower's speed, over the logged
  instants at which the ego's body is in the NV's lane (``l > l_in``, the instants of
  ``min_gap_m``); a follower slower than 0.1 m/s is left out.
* ``min_ttc_s``: the smallest bumper gap divided by the closing speed (follower minus leader
  speed) over the same instants where the gap is closing.

Both are None when the ego's body never enters the NV's lane (or, for TTC, never closes in).
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, Mapping

import numpy as np

from ..params import Scenario
from ..road import lane_thresholds

KEY = ("scenario_id", "method")
MIN_FOLLOWER_SPEED_M_S = 0.1  # below this a time headway is not meaningful


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1, "c": [2, 3]}}`` -> ``{"a.b": 1, "a.c[0]": 2, "a.c[1]": 3}``."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, name + "."))
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                out[f"{name}[{i}]"] = x
        else:
            out[name] = v
    return out


def scenario_columns(data: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario mapping as ``p.``-prefixed scalar columns (labels left out)."""
    body = {k: v for k, v in data.items() if k not in ("name", "description", "paper_result")}
    return flatten(body, "p.")


def headway_ttc(scenario: Scenario, ego: np.ndarray, nv: np.ndarray
                ) -> tuple[float | None, float | None]:
    veh, road = scenario.vehicle, scenario.road
    l_in, _ = lane_thresholds(veh, road)
    inside = ego[:, 3] > l_in
    if not np.any(inside):
        return None, None
    se, ve, sn, vn = ego[inside, 0], ego[inside, 1], nv[inside, 0], nv[inside, 1]
    gap = np.abs(se - sn) - veh.length_m
    ego_follows = se < sn
    v_f = np.where(ego_follows, ve, vn)
    v_l = np.where(ego_follows, vn, ve)
    ok = v_f > MIN_FOLLOWER_SPEED_M_S
    thw = float(np.min(gap[ok] / v_f[ok])) if np.any(ok) else None
    closing = v_f - v_l
    c = closing > 1e-9
    ttc = float(np.min(gap[c] / closing[c])) if np.any(c) else None
    return thw, ttc


def _num(x):
    if isinstance(x, (np.floating, np.integer)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def outcome(m) -> str:
    if m.collision:
        return "collision"
    if m.ran_off_ramp:
        return "off_ramp"
    if m.merged:
        return str(m.merge_position)
    return "stuck"


def result_row(res, scenario_data: Mapping[str, Any]) -> dict[str, Any]:
    """The metric columns of one :class:`~aimpc_drake.simulate.RunResult`."""
    m = res.metrics
    row: dict[str, Any] = {}
    thw, ttc = headway_ttc(res.scenario, res.ego, res.nv)
    row["min_time_headway_s"], row["min_ttc_s"] = thw, ttc
    row.update({k: _num(v) for k, v in dataclasses.asdict(m).items()})
    row["outcome"] = outcome(m)
    status = res.status_counts()
    row["steps"] = len(res.steps)
    row["steps_optimal"] = int(status.get("optimal", 0))
    row["steps_not_optimal"] = len(res.steps) - row["steps_optimal"]
    row["step_status_counts"] = json.dumps(status, sort_keys=True)
    row["backend_used"] = ",".join(res.backends_used) or "none"
    times = [float(s.solve_time_s) * 1e3 for s in res.steps if s.backend != "none"]
    row["solve_ms"] = times
    st = res.solve_time_ms()
    row["solve_ms_p50"], row["solve_ms_p95"], row["solve_ms_max"] = (
        st["median"], st["p95"], st["max"])
    rob = res.robustness_counts()
    row["robustness_counts"] = json.dumps(rob, sort_keys=True, default=str)
    q = np.asarray(res.scenario.nv_mpc.q, float)
    if len(res.alpha):
        a = np.asarray(res.alpha, float)
        last = a[-1]
        for i, x in enumerate(last):
            row[f"alpha_final[{i}]"] = _num(float(x))
        err = np.abs(a - q).sum(axis=1)
        row["imputation_error_final"] = _num(float(err[-1]))
        row["imputation_error_mean"] = _num(float(np.mean(err)))
    else:
        for i in range(3):
            row[f"alpha_final[{i}]"] = None
        row["imputation_error_final"] = row["imputation_error_mean"] = None
    return row
