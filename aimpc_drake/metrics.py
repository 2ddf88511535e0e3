"""Metrics of a closed-loop run, computed from its logs only.

Definitions (the paper leaves most of them open):

* **merged**: there is a time after which the ego's body stays fully in the main lane
  (l >= l_clear for every later logged instant), and the ego never had its front past the end of
  the acceleration lane while its body was still in it (l < l_clear);
* **merge time**: the first such instant; **merge position**: "ahead" if the ego's centre is ahead
  of the NV's at the merge time, else "behind";
* **collision**: the two vehicle rectangles (length L, width W, lanes ``lane_width`` apart per lane
  unit) overlap at any logged instant;
* **min gap**: the smallest bumper-to-bumper distance |s_e - s_n| - L over the instants at which
  the ego's body overlaps the NV's lane laterally (None if it never does);
* **NV travel**: s_NV(end) - s_NV(0); **NV hindrance**: the travel the same NV achieves in the same
  scenario without the ego's interference minus its travel in this run (>= 0 means hindered);
* **NV cost increase**: the NV's own MPC stage cost, with its true weights q, summed at the
  sampling instants t_k = k dt, k = 1..K, sum q_s (s - s_ref)^2 + q_v (v - v_ref)^2 + q_a a^2
  with s_ref(t) = s(0) + v_ref t, in this run minus in the undisturbed run.  Unlike the travel
  hindrance it cannot change sign: being held back and being pushed away from the preferred
  motion both cost the NV (a measure of social compliance, not in the paper);
* **jerk**: da/dt = (u_a - a) / tau, exact for the model with a held command, evaluated at the
  dense log instants; RMS and peak absolute value;
* **NV prediction error** (:func:`nv_prediction_error`): for every step whose applied plan
  predicts the NV, the plan's NV position and speed h seconds ahead (h in
  ``PREDICTION_HORIZONS_S``) minus what the NV then did (the dense log at t_k + h), over the
  steps for which t_k + h lies in the run; mean |error|, max |error| and the mean signed error
  (bias: > 0 the plan put the NV ahead / faster than it was);
* **weight error** (:func:`weight_error`): max over the three weights of |alpha - q| between the
  weights the joint MIQP was given and the NV's true weights q, per sampling instant; mean,
  final and max over the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import Scenario
from .road import collides, lane_thresholds


@dataclass(frozen=True)
class Metrics:
    """The measures above, for K NVs (NV 1 first): ``nv_travel_m``, ``nv_hindrance_m`` and
    ``nv_cost_increase`` are tuples, one value per NV; ``collision`` and ``min_gap_m`` are over
    every NV; ``merge_position`` is "ahead" / "behind" all target-lane NVs or "between";
    ``merge_slot`` the number of target-lane NVs ahead of the ego at the merge time and
    ``merge_gap`` the same in words; ``nv_collision`` whether two NVs' bodies overlap."""

    merged: bool
    merge_position: str | None
    merge_time_s: float | None
    ran_off_ramp: bool
    collision: bool
    min_gap_m: float | None
    nv_travel_m: tuple
    nv_hindrance_m: tuple | None
    ego_rms_jerk: float
    ego_max_jerk: float
    nv_cost_increase: tuple | None = None
    merge_slot: int | None = None
    merge_gap: str | None = None
    nv_collision: bool = False


def nv_stage_cost(scenario: Scenario, t: np.ndarray, nv: np.ndarray, i: int = 0) -> float:
    """NV ``i``'s own stage cost (its true weights) summed at the sampling instants k dt,
    k >= 1, that lie in the log ``t`` (n,), ``nv`` (n, 3)."""
    spec, dt = scenario.nvs[i], scenario.dt_s
    q, v_ref = spec.q, spec.v_ref
    K = int(np.floor(t[-1] / dt + 1e-9))
    if K < 1:
        return 0.0
    tk = dt * np.arange(1, K + 1)
    idx = np.array([int(np.argmin(np.abs(t - x))) for x in tk])
    s_ref = nv[0, 0] + v_ref * tk
    x = nv[idx]
    return float(np.sum(q[0] * (x[:, 0] - s_ref) ** 2 + q[1] * (x[:, 1] - v_ref) ** 2
                        + q[2] * x[:, 2] ** 2))


def _merge(t: np.ndarray, ego: np.ndarray, scenario: Scenario):
    """(merged, merge index or None, ran off the ramp) of the ego's log."""
    veh, road = scenario.vehicle, scenario.road
    _, l_clear = lane_thresholds(veh, road)
    se, le = ego[:, 0], ego[:, 3]
    in_main = le >= l_clear
    ran_off = bool(np.any((se + 0.5 * veh.length_m > road.ramp_end_m) & ~in_main))
    merge_idx = None  # the first index from which the ego stays in the main lane
    if in_main[-1]:
        not_main = np.flatnonzero(~in_main)
        merge_idx = 0 if not_main.size == 0 else int(not_main[-1] + 1)
    merged = merge_idx is not None and not ran_off
    return merged, (merge_idx if merged else None), ran_off


def merge_gap_name(slot: int, right: list[int]) -> str:
    """The gap a merge took, in words: ``slot`` target-lane NVs ahead of the ego (indices
    ``right``, front to back)."""
    if slot == 0:
        return f"ahead of NV {right[0] + 1}"
    if slot == len(right):
        return f"behind NV {right[-1] + 1}"
    return f"between NV {right[slot - 1] + 1} and NV {right[slot] + 1}"


def compute_metrics(scenario: Scenario, t: np.ndarray, ego: np.ndarray, nvs: np.ndarray,
                    u_a: np.ndarray, nv_free_travel_m=None, nv_free_cost=None) -> Metrics:
    """``t`` (n,), ``ego`` (n, 5), ``nvs`` (K, n, 3) NV 1 first, ``u_a`` (n,) held ego command
    at ``t``; ``nv_free_travel_m`` / ``nv_free_cost`` (K,) from the undisturbed NVs (None:
    not computed; a cost of None: that NV has no stage cost, so no cost increase)."""
    veh, road = scenario.vehicle, scenario.road
    l_in, _ = lane_thresholds(veh, road)
    specs = scenario.nvs
    nvs = np.asarray(nvs, float)
    se, le, ae = ego[:, 0], ego[:, 3], ego[:, 2]
    merged, idx, ran_off = _merge(t, ego, scenario)
    at = idx if idx is not None else 0
    right = sorted((i for i, n in enumerate(specs) if n.lane == road.nv_lane),
                   key=lambda i: -nvs[i, at, 0])
    slot = pos = gap_name = None
    if merged and right:
        slot = int(sum(nvs[i, idx, 0] >= se[idx] for i in right))
        pos = "ahead" if slot == 0 else "behind" if slot == len(right) else "between"
        gap_name = merge_gap_name(slot, right)
    elif merged:
        pos = "ahead"
    collision, gaps = False, []
    for i, n in enumerate(specs):
        sn = nvs[i, :, 0]
        collision |= bool(np.any(collides(se, le, sn, float(n.lane), veh, road)))
        if n.lane == road.nv_lane:
            gaps.extend(np.abs(se - sn)[le > l_in] - veh.length_m)
    nv_coll = False
    for i in range(len(specs)):
        for j in range(i + 1, len(specs)):
            if specs[i].lane == specs[j].lane:
                nv_coll |= bool(np.any(collides(nvs[i, :, 0], float(specs[i].lane),
                                                nvs[j, :, 0], float(specs[j].lane), veh,
                                                road)))
    travel = tuple(float(nvs[i, -1, 0] - nvs[i, 0, 0]) for i in range(len(specs)))
    hind = (None if nv_free_travel_m is None
            else tuple(float(f - tr) for f, tr in zip(nv_free_travel_m, travel)))
    cost = (None if nv_free_cost is None or any(c is None for c in nv_free_cost)
            else tuple(nv_stage_cost(scenario, t, nvs[i], i) - nv_free_cost[i]
                       for i in range(len(specs))))
    jerk = (u_a - ae) / veh.tau_s
    return Metrics(merged=merged, merge_position=pos,
                   merge_time_s=float(t[idx]) if merged else None, ran_off_ramp=ran_off,
                   collision=collision, min_gap_m=float(min(gaps)) if gaps else None,
                   nv_travel_m=travel, nv_hindrance_m=hind,
                   ego_rms_jerk=float(np.sqrt(np.mean(jerk**2))),
                   ego_max_jerk=float(np.max(np.abs(jerk))), nv_cost_increase=cost,
                   merge_slot=slot, merge_gap=gap_name, nv_collision=nv_coll)


PREDICTION_HORIZONS_S = (1.2, 2.4, 4.8)  # 3, 6, 12 steps at dt = 0.4 s; 12 <= N = 15


def _err_stats(err: np.ndarray) -> dict[str, float | None]:
    if err.size == 0:
        return {"mean_abs": None, "max_abs": None, "bias": None}
    return {"mean_abs": float(np.mean(np.abs(err))), "max_abs": float(np.max(np.abs(err))),
            "bias": float(np.mean(err))}


def nv_prediction_error(steps, t: np.ndarray, nv: np.ndarray, dt: float,
                        horizons_s=PREDICTION_HORIZONS_S, nv_index: int = 0
                        ) -> dict[str, dict]:
    """Error of each step's planned NV motion against the NV's logged motion.

    ``steps``: the controller's StepRecords (``t``, ``nv_plan`` (K, N+1, 3) or ()); ``t`` (n,),
    ``nv`` (n, 3): NV ``nv_index``'s dense log.  Returns {f"{h:g}": {"position_m": stats, "speed_m_s":
    stats, "n": steps compared}} with stats from :func:`_err_stats`.  A horizon beyond the
    plan (h > N dt) or beyond the run has n = 0 and None stats.
    """
    out = {}
    for h in horizons_s:
        i = int(round(h / dt))
        ds, dv = [], []
        if abs(i * dt - h) <= 1e-9 * max(1.0, h):
            for s in steps:
                plan = s.nv_plan[nv_index] if s.nv_plan else ()
                if len(plan) <= i or s.t + h > t[-1] + 1e-9:
                    continue
                j = int(np.argmin(np.abs(t - (s.t + h))))
                if abs(t[j] - (s.t + h)) > 1e-6:
                    continue
                ds.append(plan[i][0] - nv[j, 0])
                dv.append(plan[i][1] - nv[j, 1])
        out[f"{h:g}"] = {"position_m": _err_stats(np.asarray(ds)),
                         "speed_m_s": _err_stats(np.asarray(dv)), "n": len(ds)}
    return out


def weight_error(alpha: np.ndarray, q) -> dict[str, float | None]:
    """max_j |alpha_j - q_j| per row of ``alpha`` (n, 3): mean, final and max over rows."""
    a = np.asarray(alpha, dtype=float).reshape(-1, 3)
    if a.shape[0] == 0:
        return {"mean": None, "final": None, "max": None}
    e = np.max(np.abs(a - np.asarray(q, dtype=float)[None, :]), axis=1)
    return {"mean": float(np.mean(e)), "final": float(e[-1]), "max": float(np.max(e))}


def time_stats_ms(times_s) -> dict[str, float | None]:
    """median / p95 / max of solve times, in milliseconds."""
    a = np.asarray(list(times_s), float) * 1e3
    if a.size == 0:
        return {"median": None, "p95": None, "max": None, "n": 0}
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max()), "n": int(a.size)}
