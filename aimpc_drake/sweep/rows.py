"""One row per scenario x method: the scenario's full parameters, the run's metrics, provenance.

Every field of :class:`~aimpc_drake.metrics.Metrics` and of the run's
:class:`~aimpc_drake.safety_measures.SafetyMeasures` becomes a column, so a measure another module
adds to either appears in the sweep without a change here.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, Mapping

import numpy as np


KEY = ("scenario_id", "method")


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
    row.update({k: _num(v) for k, v in dataclasses.asdict(m).items()})
    if res.safety is not None:
        row.update({k: _num(v) for k, v in res.safety.to_json().items()})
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
