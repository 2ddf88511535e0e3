"""One row per scenario x method: the scenario's full parameters, the run's metrics, provenance.

Every field of :class:`~aimpc_drake.metrics.Metrics` and of the run's
:class:`~aimpc_drake.safety_measures.SafetyMeasures` becomes a column, so a measure another module
adds to either appears in the sweep without a change here.

Every column keeps one number per run, so that rows of any K share one schema and one report.  A per-NV measure's column is the traffic's total (:data:`PER_NV_SUM`:
sum over the NVs of travel, hindrance and cost increase), a safety measure's is the worst over
the target-lane NVs (:data:`SAFETY_WORST`), the imputation error is the mean over the NVs;
the per-NV values are in ``name[i]`` columns (i = 0 .. K-1, NV 1 first; None for a left-lane
NV's safety measures).
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, Mapping

import numpy as np

from ..faults import faults_injected


KEY = ("scenario_id", "method")
PER_NV_SUM = ("nv_travel_m", "nv_hindrance_m", "nv_cost_increase")
SAFETY_WORST = {"lane_entry_time_s": min, "min_time_headway_s": min, "min_ttc_s": min,
                "max_drac_m_s2": max, "pet_s": min, "ramp_margin_m": min}
SAFETY_PER_NV = ("min_time_headway_s", "min_ttc_s", "max_drac_m_s2", "pet_s")  # the others
                                                          # are the ego's (lane entry, ramp)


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
    """The metric columns of one :class:`~aimpc_drake.simulate.RunResult` (any K)."""
    m = res.metrics
    row: dict[str, Any] = {}
    row.update({k: _num(v) for k, v in dataclasses.asdict(m).items() if k not in PER_NV_SUM})
    row["n_nv"] = res.n_nv
    row.update(_per_nv_columns(res))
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
    rob = {"faults_injected": faults_injected(res.steps),
           "nv_status_counts": [res.nv_status_counts(i) for i in range(res.n_nv)]}
    if len(res.estimator_status):
        rob["estimator_status_counts"] = [res.estimator_status_counts(i)
                                          for i in range(res.n_nv)]
    row["robustness_counts"] = json.dumps(rob, sort_keys=True, default=str)
    row.update(_imputation(res))
    return row


def _per_nv_columns(res) -> dict[str, Any]:
    """Totals, worst safety measures and ``name[i]`` columns of a run (module docstring)."""
    m = res.metrics
    out: dict[str, Any] = {}
    for name in PER_NV_SUM:
        vals = getattr(m, name)
        if vals is None:
            out[name] = None
            continue
        vals = [_num(float(v)) for v in vals]
        for i, v in enumerate(vals):
            out[f"{name}[{i}]"] = v
        out[name] = None if any(v is None for v in vals) else float(sum(vals))
    per_nv = [None if sm is None else sm.to_json() for sm in res.safety]
    for name, worst in SAFETY_WORST.items():
        vals = [None if s is None else _num(s[name]) for s in per_nv]
        if name in SAFETY_PER_NV:
            for i, v in enumerate(vals):
                out[f"{name}[{i}]"] = v
        known = [v for v in vals if v is not None]
        out[name] = worst(known) if known else None
    return out


def _imputation(res) -> dict[str, Any]:
    """NV 1's final weight estimate and the weight error (``metrics.weight_error``, the max-abs
    norm, 0..1) per NV and its mean over the NVs (None without estimates, e.g. the cv and ca
    baselines, or without true weights)."""
    out: dict[str, Any] = {}
    errs = [res.weight_error(i) for i in range(res.n_nv)]
    if not len(res.alpha) or res.alpha.shape[1] == 0:
        for i in range(3):
            out[f"alpha_final[{i}]"] = None
    else:
        for i, x in enumerate(res.alpha[0, -1]):
            out[f"alpha_final[{i}]"] = _num(float(x))
    if any(e is None or e["final"] is None for e in errs):
        out["imputation_error_final"] = out["imputation_error_mean"] = None
        return out
    for i, e in enumerate(errs):
        out[f"imputation_error_final[{i}]"] = _num(e["final"])
    out["imputation_error_final"] = _num(float(np.mean([e["final"] for e in errs])))
    out["imputation_error_mean"] = _num(float(np.mean([e["mean"] for e in errs])))
    return out
