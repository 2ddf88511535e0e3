"""Switching-NV study: does adaptation pay when the NV changes its nature mid-run, and which
tracking option of the estimator to use (docs/switching.md).

**Switching scenarios** (``--n``, default 300, plus ``--n // 10`` driver-model switches).
Scenario i is drawn from ``numpy.random.default_rng([seed, i])`` on top of scenario A: NV 1
starts with one nature of the simplex's corners and middle, s = (1, 0, 0), v = (0, 1, 0),
a = (0, 0, 1), m = (1/3, 1/3, 1/3), and switches to another (the 12 ordered pairs in turn,
both directions); the trigger cycles through ``time`` (a time in [1, 4] s), ``ego_crosses_line``
and ``gap_below`` (a gap in [4, 12] m, NV 1 starting farther than that); ego and NV speeds are
uniform in [8, 16] m/s, the offset in [-15, 15] m (farther than the trigger gap);
2 in 7 have K = 2: NV 2 in the same lane 15-30 m behind NV 1, +-1 m/s, with a fixed nature of
the four (it never switches: its change alarms are false alarms).  The driver-model switches
(K = 1) turn NV 1 from its QCQP into the ``aggressive`` rule driver at a time or a gap (not at
the line crossing: an aggressive NV yields once the ego's body is in its lane, so it would be
IDM from there on); they have no weights after the switch: no tracking delay, no
oracle-tracking.  Every scenario is
written to ``OUT/scenarios/<id>.yaml`` and reproduces with ``aimpc run --scenario FILE
--method M --backend bnb --json`` (plus ``estimator`` keys for the tracking options, see
``LABELS``).

**Methods** (``LABELS``): aiMPC with the paper's window (r = 3), with each tracking option of
``params.EstimatorParams`` (a shorter window r = 2; discounted residuals r = 6, lambda = 0.5; a
change detector that shrinks / restarts the window; the receding-horizon fit, alone, with the
detector, with r = 2, and with ``degenerate: nearest`` at r = 3 and r = 2), non-adaptive, oracle-before (``oracle``: each NV's first nature
throughout), oracle-tracking (the NVs' true current weights at every step), CV and CA.

**Non-switching scenarios** (``--n-random``, default 60): ``analysis/random_study.py``'s draws
(its seed), run by aiMPC and each tracking option: false alarms (``CHANGE_DETECTED`` on an NV
that never switches, per step) and the paired merge rate and jerk against the paper's window.

Tracking delays are measured to the new weights and to the set of weights that plan as they
do over the window (``tracking.equivalent_delay``); ``--why-late LABEL`` re-runs the switches
LABEL did not track within 2.4 s and says, per switch, whether the weights were identifiable.

Each finished run is one JSON line of ``OUT/runs.jsonl``; a rerun skips the (scenario, label)
pairs already there.  ``OUT/summary.json``, ``OUT/tables.md`` and ``OUT/tracking.png`` (the
estimate against the truth around a switch) are written at the end (``--summary-only``: only
them).  ``--quick``: 36 switching + 6 model-switch + 6 random scenarios.

Usage::

    nice -n 10 python analysis/switching_study.py --out results/switching_study --workers 1
    python analysis/switching_study.py --out /tmp/sw --quick
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

SEED = 20261224
NATURES = {"s": (1.0, 0.0, 0.0), "v": (0.0, 1.0, 0.0), "a": (0.0, 0.0, 1.0),
           "m": (1 / 3, 1 / 3, 1 / 3)}
PAIRS = [(a, b) for a in NATURES for b in NATURES if a != b]
TRIGGERS = ("time", "ego_crosses_line", "gap_below")
SPEED_RANGE = (8.0, 16.0)     # [m/s]
OFFSET_MAX = 15.0             # [m]
STEP_TIME_LIMIT_S = 30.0      # [s] per MIQP step: the study measures the method, not the load
REFERENCE = "aimpc"
DURATION_S = 8.0              # [s] the runs' length (scenario A's, the paper's)
#: [s] a switch counts in the delay statistics if the run has this much time left after it: a
#: delay of 2.4 s (the p90 target) is then observable (the last estimate, logged at 8 s, is
#: made at 7.6 s); later switches are reported apart (censored by the end of the run)
OBSERVABLE_S = 2.8
#: [s] the p90 target of the tracking delay: the identification table counts the switches whose
#: commands do not decide the new weights by then
IDENT_LIMIT_S = 2.4
#: label -> (method, estimator keys)
LABELS = {
    "aimpc": ("aimpc", {}),
    "aimpc-r2": ("aimpc", {"r": 2}),
    "aimpc-forget": ("aimpc", {"r": 6, "forgetting": 0.5}),
    "aimpc-shrink": ("aimpc", {"change": "shrink"}),
    "aimpc-restart": ("aimpc", {"change": "restart"}),
    "aimpc-receding": ("aimpc", {"fit": "receding"}),
    "aimpc-receding-shrink": ("aimpc", {"fit": "receding", "change": "shrink"}),
    "aimpc-receding-r2": ("aimpc", {"fit": "receding", "r": 2}),
    "aimpc-receding-nearest": ("aimpc", {"fit": "receding", "degenerate": "nearest"}),
    "aimpc-receding-r2-nearest": ("aimpc", {"fit": "receding", "r": 2,
                                            "degenerate": "nearest"}),
    "nonadaptive": ("nonadaptive", {}),
    "oracle-before": ("oracle", {}),
    "oracle-tracking": ("oracle-tracking", {}),
    "cv": ("cv", {}),
    "ca": ("ca", {}),
}
TRACKERS = [k for k, (m, _) in LABELS.items() if m == "aimpc"]


def _q(name: str) -> list[float]:
    return list(NATURES[name])   # exact (1/3 written in full: the weights must sum to 1)


def draw_switching(seed: int, i: int, n: int) -> dict:
    """Switching scenario i as a scenario-file mapping plus its design labels (deterministic
    in (seed, i)); i >= n: a driver-model switch."""
    rng = np.random.default_rng([seed, i])
    model_switch = i >= n
    j = i - n if model_switch else i
    before, after = PAIRS[j % len(PAIRS)]
    trigger = TRIGGERS[(j // len(PAIRS)) % len(TRIGGERS)]
    if model_switch and trigger == "ego_crosses_line":
        trigger = "gap_below"
    K = 2 if not model_switch and j % 7 in (3, 6) else 1   # 2 in 7 scenarios: two NVs
    ev, nv = (round(float(x), 2) for x in rng.uniform(*SPEED_RANGE, 2))
    sw: dict = {"trigger": trigger}
    if trigger == "time":
        sw["time_s"] = round(float(rng.uniform(1.0, 4.0)), 2)
    gap = round(float(rng.uniform(4.0, 12.0)), 1)
    if trigger == "gap_below":
        sw["gap_m"] = gap
    lo = gap + 4.5 + 2.0 if trigger == "gap_below" else 0.0   # start farther than the trigger
    off = round(float(rng.choice([-1.0, 1.0]) * rng.uniform(lo, max(lo, OFFSET_MAX) + 1e-9)), 2)
    if model_switch:
        sw["model"] = "aggressive"
    else:
        sw["q"] = _q(after)
    nv1 = {"lane": 1, "offset_m": off, "v0_m_s": nv, "q": _q(before), "switch": sw}
    nvs = [nv1]
    nature2 = None
    if K == 2:
        nature2 = list(NATURES)[int(rng.integers(len(NATURES)))]
        v2 = round(float(np.clip(nv + rng.uniform(-1.0, 1.0), *SPEED_RANGE)), 2)
        nvs.append({"lane": 1, "offset_m": round(off - float(rng.uniform(15.0, 30.0)), 2),
                    "v0_m_s": v2, "q": _q(nature2)})
    sid = f"sw{i:04d}"
    data = {"name": sid, "description": f"{before}->{'aggressive' if model_switch else after} "
                                         f"on {trigger}, K = {K}",
            "initial": {"ego_v0_m_s": ev}, "nvs": nvs}
    return {"id": sid, "kind": "model" if model_switch else "weights", "before": before,
            "after": "aggressive" if model_switch else after, "trigger": trigger, "K": K,
            "ego_speed": ev, "nv_speed": nv, "nv_offset": off, "nv2": nature2,
            "scenario": data}


def draw_random(i: int) -> dict:
    """Non-switching scenario i: ``analysis/random_study.py``'s draw (its seed)."""
    from aimpc_drake.params import load_scenario  # noqa: F401  (library import check)
    sys.path.insert(0, str(Path(__file__).parent))
    from random_study import draw   # the study's own sampler: one definition of its scenarios

    d = draw(20261215, i)
    data = {"name": f"rnd{i:04d}", "initial": {"ego_v0_m_s": d["ego_speed"],
                                               "nv_v0_m_s": d["nv_speed"],
                                               "nv_offset_m": d["nv_offset"]},
            "nv_mpc": {"q": d["nv_weights"]}}
    return {"id": f"rnd{i:04d}", "kind": "none", "K": 1, "scenario": data}


def build(design: dict, label: str):
    from aimpc_drake.params import load_scenario, scenario_from_dict
    from aimpc_drake.sweep.space import scenario_to_dict

    base = scenario_to_dict(load_scenario("A"))
    data = dict(design["scenario"])
    est = LABELS[label][1]
    if est:
        data["estimator"] = dict(est)
    merged = {**{k: v for k, v in base.items() if k in ("nv_mpc",)}, **data}
    if "nvs" in data:   # NV 1 lives in nvs[0]: drop A's single-NV weights (given in one place)
        merged.pop("nv_mpc", None)
    return scenario_from_dict(merged)


def _num(x):
    return None if x is None or not np.isfinite(x) else float(x)


def run_one(job: tuple[dict, str]) -> dict:
    """One closed loop of ``design`` by ``label``; its record (never raises)."""
    design, label = job
    from aimpc_drake.safety_measures import safety_checks
    from aimpc_drake.simulate import run_closed_loop

    rec = {k: v for k, v in design.items() if k != "scenario"}
    rec["label"] = label
    t0 = time.perf_counter()
    try:
        sc = build(design, label)
        r = run_closed_loop(sc, LABELS[label][0], backend="bnb", hindrance=True,
                            time_limit_s=STEP_TIME_LIMIT_S)
        out = r.to_json()
    except Exception as exc:  # noqa: BLE001 - a study records, it does not stop
        rec.update(error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)
        return rec
    K = r.n_nv
    chk = [safety_checks(sc, r.t, r.ego, r.nv[i], r.command[:, 0]) for i in range(K)
           if sc.nvs[i].lane == sc.road.nv_lane]
    nv1 = out["nvs"][0]
    rec.update(
        merged=bool(out["merged"]), merge_position=out["merge_position"],
        collision=bool(out["collision"]) or any(c["collision"] for c in chk),
        ramp_overrun=any(c["ramp_overrun"] for c in chk),
        ego_rms_jerk=out["ego_rms_jerk"],
        nv_cost_increase=_num(nv1["cost_increase"]),
        pred_err_1_2=nv1["nv_prediction_error"]["1.2"]["position_m"]["mean_abs"],
        statuses=out["solver_status_counts"], wall_s=round(time.perf_counter() - t0, 3))
    tracking = [tr for tr in (r.tracking(i) for i in range(K)) if tr is not None]
    rec["tracking"] = []
    for tr in tracking:
        sw = tr.get("switch") or {}
        rec["tracking"].append({
            "nv": tr["nv"], "switched": sw.get("switched"), "t_switch": sw.get("time_s"),
            "delay_s": tr.get("tracking_delay_s"),
            "delay_equiv_s": tr.get("tracking_delay_equivalent_s"),
            "alarms": tr.get("change_alarms"),
            "pred_err_around": (tr.get("prediction_error_1.2s_around_switch") or {}).get(
                "position_m", {}).get("mean_abs")})
    sw1 = rec["tracking"][0] if rec["tracking"] else None
    q1 = NATURES.get(design.get("after")) if design.get("kind") == "weights" else None
    if sw1 is not None and sw1["nv"] == 1 and sw1["switched"] and q1 is not None:
        from aimpc_drake.tracking import identification_delay

        ot, nv_obs, ego_obs = r.observations()
        ident = identification_delay(sc, 0, ot, nv_obs[0], ego_obs, sw1["t_switch"], q1)
        sw1["delay_ident_s"] = ident["delay_s"]
        sw1["ident_steps_counted"] = [ident["steps"], ident["counted"]]
        sw1["ident_radius"] = ident["radius"]
    if r.method == "aimpc":
        rec["alarms_per_nv"] = [int(np.sum(s[:, 0] == 6)) for s in r.estimator_status]
        rec["est_steps"] = int(len(r.estimator_status[0]))
    if len(r.alpha_t):
        rec["alpha_t"] = [round(float(x), 4) for x in r.alpha_t]
        rec["alpha"] = [[round(float(x), 4) for x in a] for a in r.alpha[0]]
    return rec


def _done(path: Path) -> set[tuple[str, str]]:
    if not path.exists():
        return set()
    return {(r["id"], r["label"]) for r in map(json.loads, path.read_text().splitlines())
            if r}


# ----------------------------------------------------------------------------- summary

def _pct(values, q):
    """The empirical q-th percentile (inverted CDF: a value of the sample, "never" = inf)."""
    vals = [np.inf if v is None else v for v in values]
    return None if not vals else float(np.percentile(vals, q, method="inverted_cdf"))


def summarise(recs: list[dict]) -> dict:
    from aimpc_drake.params import SweepStats
    from aimpc_drake.sweep.report import bootstrap_mean, sign_test, wilson

    st = SweepStats()
    ok = [r for r in recs if "error" not in r]
    sw = [r for r in ok if r["kind"] in ("weights", "model")]
    rnd = [r for r in ok if r["kind"] == "none"]
    out: dict = {"errors": [(r["id"], r["label"], r["error"]) for r in recs if "error" in r],
                 "switching": {}, "tracking": {}, "paired": {}, "random": {},
                 "random_paired": {}}
    # Only scenarios every label completed count (paired by construction); oracle-tracking is
    # not run on the model switches, so those compare the others only.
    ids = {r["id"] for r in sw}

    def rows(label, pool, kinds=("weights", "model")):
        return [r for r in pool if r["label"] == label and r["kind"] in kinds]

    for label in LABELS:
        rs = rows(label, sw)
        if not rs:
            continue
        n = len(rs)
        k = sum(r["merged"] for r in rs)
        rate, lo, hi = wilson(k, n, st.confidence)
        e = {"runs": n, "merged": k, "merge_rate": [rate, lo, hi],
             "collisions": sum(r["collision"] for r in rs),
             "ramp_overruns": sum(r["ramp_overrun"] for r in rs)}
        for name, vals in (("ego_rms_jerk", [r["ego_rms_jerk"] for r in rs]),
                           ("nv_cost_increase", [r["nv_cost_increase"] for r in rs]),
                           ("pred_err_1_2", [r["pred_err_1_2"] for r in rs]),
                           ("pred_err_around",
                            [r["tracking"][0]["pred_err_around"] for r in rs if r["tracking"]])):
            m, lo, hi, nn = bootstrap_mean(vals, st)
            e[name] = [m, lo, hi, nn]
        out["switching"][label] = e
    # Tracking: NV 1's weight switches that happened.
    for label in [*TRACKERS, "oracle-tracking"]:
        switched = [r for r in rows(label, sw, ("weights",)) if r["tracking"]
                    and r["tracking"][0]["switched"]]
        rs = [r for r in switched
              if r["tracking"][0]["t_switch"] <= DURATION_S - OBSERVABLE_S + 1e-9]
        if not rs:
            continue
        d = [r["tracking"][0]["delay_s"] for r in rs]
        tracked = [x for x in d if x is not None]
        never = sum(1 for r in rows(label, sw, ("weights",))
                    if r["tracking"] and not r["tracking"][0]["switched"])
        e = {"switched": len(switched), "not_switched": never, "late": len(switched) - len(rs),
             "switches": len(rs), "tracked": len(tracked),
             "delay_median_s": _pct(d, 50), "delay_p90_s": _pct(d, 90),
             "delay_median_tracked_s": float(np.median(tracked)) if tracked else None,
             "by_trigger": {}, "by_K": {}}
        # The delay to the set of weights that plan as the new ones (records of this code)
        de = [r["tracking"][0].get("delay_equiv_s", "missing") for r in rs]
        if "missing" not in de:
            e["equiv_tracked"] = sum(x is not None for x in de)
            e["delay_equiv_median_s"] = _pct(de, 50)
            e["delay_equiv_p90_s"] = _pct(de, 90)
        # When the commands since the switch single the new weights out (records of this code)
        di = [r["tracking"][0].get("delay_ident_s", "missing") for r in rs]
        if "missing" not in di:
            lim = IDENT_LIMIT_S + 1e-9
            late = [x is None or x > lim for x in d]
            late_i = [x is None or x > lim for x in di]
            e["ident"] = {
                "identified": sum(x is not None for x in di),
                "median_s": _pct(di, 50), "p90_s": _pct(di, 90),
                "not_by_limit": sum(late_i),
                "late_but_identified": sum(a and not b for a, b in zip(late, late_i)),
                "faster_than_data": sum(1 for x, y in zip(d, di) if x is not None
                                        and (y is None or x < y - 1e-9))}
        pa = [r["tracking"][0]["pred_err_around"] for r in rs
              if r["tracking"][0]["pred_err_around"] is not None]
        e["pred_err_around_mean"] = float(np.mean(pa)) if pa else None
        for trig in TRIGGERS:
            dd = [r["tracking"][0]["delay_s"] for r in rs if r["trigger"] == trig]
            e["by_trigger"][trig] = {"n": len(dd), "median": _pct(dd, 50), "p90": _pct(dd, 90)}
        for K in (1, 2):
            dd = [r["tracking"][0]["delay_s"] for r in rs if r["K"] == K]
            e["by_K"][str(K)] = {"n": len(dd), "median": _pct(dd, 50), "p90": _pct(dd, 90)}
        if LABELS[label][0] == "aimpc":
            al = [r["tracking"][0]["alarms"] or {} for r in rs]
            e["detected"] = sum(a.get("first_alarm_delay_s") is not None for a in al)
            pre = sum(a.get("false_alarms", 0) for a in al)
            pre_steps = sum(int(round((r["tracking"][0]["t_switch"] or 0) / 0.4)) for r in rs)
            nv2 = [r for r in rows(label, sw) if r["K"] == 2]
            f2 = sum(r["alarms_per_nv"][1] for r in nv2)
            s2 = sum(r["est_steps"] for r in nv2)
            e["false_alarms_before_switch"] = [pre, pre_steps]
            e["false_alarms_nv2"] = [f2, s2]
        out["tracking"][label] = e
    # Paired against the paper's window, on the switching scenarios.
    ref = {r["id"]: r for r in rows(REFERENCE, sw)}
    for label in LABELS:
        if label == REFERENCE:
            continue
        other = {r["id"]: r for r in rows(label, sw)}
        common = sorted(set(ref) & set(other))
        if not common:
            continue
        out["paired"][label] = _paired(ref, other, common, st, sign_test, bootstrap_mean)
    # Non-switching random scenarios: false alarms and the cost of each option.
    for label in TRACKERS:
        rs = rows(label, rnd, ("none",))
        if not rs:
            continue
        alarms = sum(r["alarms_per_nv"][0] for r in rs)
        steps = sum(r["est_steps"] for r in rs)
        k = sum(r["merged"] for r in rs)
        m, lo, hi, nn = bootstrap_mean([r["ego_rms_jerk"] for r in rs], st)
        out["random"][label] = {"runs": len(rs), "alarms": alarms, "steps": steps,
                                "false_alarm_rate": alarms / steps if steps else None,
                                "runs_with_alarm": sum(r["alarms_per_nv"][0] > 0 for r in rs),
                                "merged": k, "collisions": sum(r["collision"] for r in rs),
                                "ramp_overruns": sum(r["ramp_overrun"] for r in rs),
                                "ego_rms_jerk": [m, lo, hi, nn]}
    rref = {r["id"]: r for r in rows(REFERENCE, rnd, ("none",))}
    for label in TRACKERS:
        if label == REFERENCE:
            continue
        other = {r["id"]: r for r in rows(label, rnd, ("none",))}
        common = sorted(set(rref) & set(other))
        if not common:
            continue
        out["random_paired"][label] = _paired(rref, other, common, st, sign_test,
                                              bootstrap_mean)
    out["scenarios"] = {"switching": len(ids), "random": len({r["id"] for r in rnd})}
    return out


PAIRED = (("merged", "higher"), ("ego_rms_jerk", "lower"), ("nv_cost_increase", "lower"),
          ("pred_err_1_2", "lower"))


def _paired(ref, other, common, st, sign_test, bootstrap_mean) -> dict:
    """Per measure: wins / ties / losses of the reference (the paper's window) against the
    method, the sign test's p, and the mean difference (reference - method) with its bootstrap
    interval."""
    e = {"scenarios": len(common)}
    for name, better in PAIRED:
        w = t = l = 0
        diffs = []
        for sid in common:
            a, b = ref[sid].get(name), other[sid].get(name)
            if a is None or b is None:
                continue
            a, b = float(a), float(b)
            diffs.append(a - b)
            if abs(a - b) <= st.tie_rel_tol * max(abs(a), abs(b), 1.0):
                t += 1
            elif (a > b) == (better == "higher"):
                w += 1
            else:
                l += 1
        m, lo, hi, n = bootstrap_mean(diffs, st)
        e[name] = {"wins": w, "ties": t, "losses": l, "p": sign_test(w, l),
                   "mean_diff": [m, lo, hi]}
    return e


def _f(x, nd=2):
    if x is None:
        return "–"
    if isinstance(x, float) and np.isinf(x):
        return "never"
    return f"{x:.{nd}f}"


def _ci(v, nd=2, pct=False):
    if v is None or v[0] is None:
        return "–"
    k = 100.0 if pct else 1.0
    return f"{_f(v[0] * k, nd)} [{_f(v[1] * k, nd)}, {_f(v[2] * k, nd)}]"


def tables(s: dict) -> str:
    L = ["### Switching scenarios: outcome per method", "",
         f"{s['scenarios']['switching']} scenarios; 95 % Wilson (merge rate) and bootstrap "
         "(means) intervals. Prediction error: the MIQP plan's NV position error at +1.2 s, "
         "over the run / over the plans from 1.2 s before to 2.4 s after the switch (NV 1).", "",
         "| method | runs | merged % | collisions | ramp overruns | RMS jerk [m/s^3] "
         "| NV cost increase | pred. error [m] | around the switch [m] |",
         "|---|---|---|---|---|---|---|---|---|"]
    for label, e in s["switching"].items():
        L.append(f"| {label} | {e['runs']} | {_ci(e['merge_rate'], 1, True)} | "
                 f"{e['collisions']} | {e['ramp_overruns']} | {_ci(e['ego_rms_jerk'])} | "
                 f"{_ci(e['nv_cost_increase'])} | {_ci(e['pred_err_1_2'])} | "
                 f"{_ci(e['pred_err_around'])} |")
    L += ["", "### Tracking NV 1's weight switch", "",
          "Delay: from the switch to the estimator update that made the first estimate within "
          "0.1 (max norm) of the new weights (the MIQP uses it 0.4 s later, as it uses "
          "oracle-tracking's weights), over the switches with at least "
          f"{OBSERVABLE_S:g} s of the run left (late: switched after that; not switched: the "
          "event never came); \"never\": not within 0.1 by the end of the run, counted as "
          "infinite. To the equivalent set: the same, to within 0.1 of the set of weights "
          "that give NV 1 the same plans as its new weights over the new nature's last 3 "
          "steps (never longer). Pred. error: the MIQP plan's NV position error at +1.2 s, "
          "plans from 1.2 s before to 2.4 s after the switch, mean over these switches. False "
          "alarms: CHANGE_DETECTED before the switch (NV 1) and on NV 2, "
          "which never switches (K = 2), per estimator step.", "",
          "| estimator | switches | late / not switched | tracked | delay median [s] "
          "| delay p90 [s] | to the equivalent set: tracked, median / p90 [s] "
          "| pred. error around the switch [m] | detected | false alarms before switch "
          "| on NV 2 |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, e in s["tracking"].items():
        fa = e.get("false_alarms_before_switch")
        f2 = e.get("false_alarms_nv2")
        eq = ("–" if "delay_equiv_median_s" not in e else
              f"{e['equiv_tracked']}, {_f(e['delay_equiv_median_s'])} / "
              f"{_f(e['delay_equiv_p90_s'])}")
        L.append(f"| {label} | {e['switches']} | {e['late']} / {e['not_switched']} | "
                 f"{e['tracked']} | {_f(e['delay_median_s'])} | "
                 f"{_f(e['delay_p90_s'])} | {eq} | {_f(e.get('pred_err_around_mean'))} | "
                 f"{e.get('detected', '–')} | "
                 + ("–" if fa is None else f"{fa[0]} / {fa[1]}") + " | "
                 + ("–" if f2 is None else f"{f2[0]} / {f2[1]}") + " |")
    L += ["", "### When the commands identify the new weights", "",
          "Identification delay: from the switch to the first sampling instant by which every "
          "weight (grid step 0.05, and the new weights) whose model commands reproduce all the "
          "commands observed since the switch (to 1e-3 m/s^2) is within 0.1 of the new "
          "weights; no estimator that reads the commands can be sure of them sooner "
          f"(`tracking.identification_delay`). Not by {IDENT_LIMIT_S:g} s: the data leave "
          f"weights more than 0.1 away as exact at {IDENT_LIMIT_S:g} s after the switch; late "
          f"though identified: the estimate was not within 0.1 by {IDENT_LIMIT_S:g} s, the "
          "data were; sooner than the data: the estimate was within 0.1 before they decided "
          "it (its prior).", "",
          "| estimator | switches | identified by the end | identification median / p90 [s] "
          f"| not by {IDENT_LIMIT_S:g} s | late though identified | sooner than the data |",
          "|---|---|---|---|---|---|---|"]
    for label, e in s["tracking"].items():
        i = e.get("ident")
        if i is None:
            continue
        n = e["switches"]
        L.append(f"| {label} | {n} | {i['identified']} | {_f(i['median_s'])} / "
                 f"{_f(i['p90_s'])} | {i['not_by_limit']} ({100 * i['not_by_limit'] / n:.1f} %)"
                 f" | {i['late_but_identified']} | {i['faster_than_data']} |")
    L += ["", "Delay median / p90 [s] by trigger and K:", "",
          "| estimator | " + " | ".join(TRIGGERS) + " | K = 1 | K = 2 |",
          "|---|" + "---|" * (len(TRIGGERS) + 2)]
    for label, e in s["tracking"].items():
        cells = [f"{_f(e['by_trigger'][t]['median'])} / {_f(e['by_trigger'][t]['p90'])} "
                 f"(n {e['by_trigger'][t]['n']})" for t in TRIGGERS]
        cells += [f"{_f(e['by_K'][k]['median'])} / {_f(e['by_K'][k]['p90'])} "
                  f"(n {e['by_K'][k]['n']})" for k in ("1", "2")]
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    for title, key in (("Paired against aimpc (the paper's window), switching scenarios",
                        "paired"),
                       ("Paired against aimpc (the paper's window), non-switching random "
                        "scenarios", "random_paired")):
        L += ["", f"### {title}", "",
              "W / T / L: the paper's window better / tied / worse; p: two-sided sign test; "
              "diff: mean (paper window - method) with its bootstrap interval.", "",
              "| method | scenarios | merged W/T/L (p) | RMS jerk W/T/L (p) | jerk diff "
              "| NV cost W/T/L (p) | pred. error W/T/L (p) | pred. error diff [m] |",
              "|---|---|---|---|---|---|---|---|"]
        for label, e in s[key].items():
            def wtl(name):
                x = e[name]
                return f"{x['wins']}/{x['ties']}/{x['losses']} ({_f(x['p'], 3)})"
            L.append(f"| {label} | {e['scenarios']} | {wtl('merged')} | {wtl('ego_rms_jerk')} "
                     f"| {_ci(e['ego_rms_jerk']['mean_diff'])} | {wtl('nv_cost_increase')} "
                     f"| {wtl('pred_err_1_2')} | {_ci(e['pred_err_1_2']['mean_diff'])} |")
    L += ["", "### Non-switching random scenarios: false alarms and outcome", "",
          "| estimator | runs | false alarms / steps | rate % | runs with an alarm "
          "| merged | collisions | ramp overruns | RMS jerk |",
          "|---|---|---|---|---|---|---|---|---|"]
    for label, e in s["random"].items():
        rate = e["false_alarm_rate"]
        L.append(f"| {label} | {e['runs']} | {e['alarms']} / {e['steps']} | "
                 f"{_f(None if rate is None else 100 * rate, 1)} | {e['runs_with_alarm']} | "
                 f"{e['merged']} | {e['collisions']} | {e['ramp_overruns']} | "
                 f"{_ci(e['ego_rms_jerk'])} |")
    if s["errors"]:
        L += ["", f"Runs that raised: {len(s['errors'])} (first: {s['errors'][0]})"]
    return "\n".join(L) + "\n"


#: the figure's estimators: the paper's window, the receding fit, and its degenerate: nearest
#: options at r = 3 and r = 2
FIGURE_LABELS = ("aimpc", "aimpc-receding", "aimpc-receding-nearest",
                 "aimpc-receding-r2-nearest")


def figure(recs: list[dict], path: Path, labels=FIGURE_LABELS):
    """NV 1's estimate (as the MIQP uses it) against its true weights around a switch: the
    first K = 1 time-triggered scenario (v -> a, else a -> v, else m -> s) switching after
    2.8 s in which every label in ``labels`` ran and the receding fit had the first nature
    to 0.1 at the switch, so the figure shows the lag, not the first fit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {}
    for r in recs:
        if "error" not in r and r["kind"] == "weights" and r["K"] == 1:
            by.setdefault(r["id"], {})[r["label"]] = r

    def settled(r, q0, t_sw):
        a = np.asarray(r["alpha"])
        k = int(np.searchsorted(np.asarray(r["alpha_t"]), t_sw - 1e-9))
        return k < len(a) and np.abs(a[k] - q0).max() <= 0.1

    pick = None
    for (b, a) in (("v", "a"), ("a", "v"), ("m", "s")):
        for sid in sorted(by):
            d = by[sid]
            r0 = next(iter(d.values()))
            tr = r0["tracking"][0]
            if ((r0["before"], r0["after"], r0["trigger"]) == (b, a, "time") and tr["switched"]
                    and 2.8 - 1e-9 <= tr["t_switch"] <= DURATION_S - OBSERVABLE_S + 1e-9
                    and all(lb in d and "alpha" in d[lb] for lb in labels)
                    and settled(d[labels[1]], np.array(NATURES[b]), tr["t_switch"])):
                pick = sid
                break
        if pick:
            break
    if pick is None:
        return None
    d = by[pick]
    r0 = d[labels[0]]
    t_sw = r0["tracking"][0]["t_switch"]
    q0, q1 = np.array(NATURES[r0["before"]]), np.array(NATURES[r0["after"]])
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    styles = ("-", "--", "-.", ":")
    for j, ax in enumerate(axes):
        tt = np.linspace(0, DURATION_S, 801)
        ax.plot(tt, np.where(tt >= t_sw, q1[j], q0[j]), "k-", lw=4, alpha=0.25, label="truth")
        for lb, ls in zip(labels, styles):
            a = np.asarray(d[lb]["alpha"])
            delay = d[lb]["tracking"][0]["delay_s"]
            text = "never" if delay is None else f"{delay:.1f} s"
            ax.step(d[lb]["alpha_t"], a[:, j], where="post", ls=ls, lw=1.6,
                    label=f"{lb} (delay {text})")
        ax.axvline(t_sw, color="grey", ls=":")
        ax.set_title(("alpha_s", "alpha_v", "alpha_a")[j])
        ax.set_xlabel("t [s] (estimate as the MIQP uses it)")
    axes[0].set_ylabel("weight")
    axes[-1].legend(fontsize=7, loc="center right")
    fig.suptitle(f"{pick}: NV 1 {r0['before']} -> {r0['after']} at {t_sw:.1f} s "
                 f"(ego {r0['ego_speed']} m/s, NV {r0['nv_speed']} m/s, offset "
                 f"{r0['nv_offset']} m); python analysis/switching_study.py", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pick


def why_late(recs: list[dict], label: str, seed: int = SEED, limit_s: float = 2.4) -> dict:
    """Re-run ``label``'s observable weight switches that were not tracked within ``limit_s``
    and, over the estimates made in the ``limit_s`` after the switch, count what the estimator
    did (its status per update), how often NV 1's command was on a bound of its admissible
    range (u_min or the lines m v + b, to 1e-3 m/s^2: there the constraint, not the cost,
    sets the command), and how large the set of weights equivalent to the new ones was
    (``tracking.equivalent_sets``: the weights that plan as the true ones over the new
    nature's steps in the window; its width, max over the weights of max - min) and whether
    the estimate was in it (within 0.1).  Per switch the verdict is: ``not modelled`` (the
    receding model explains none of the new nature's steps in that time: the NV softened its
    keep-out, and its softened problem does not give the NV's commands either), ``softened
    keep-out`` (the same, but the softened problem with the new weights gives the NV's
    command at some step, to ``EQUIV_U_TOL``: the fit explains those steps, the equivalent
    set, made of the hard problem's stationarity, has none), ``equivalent`` (the estimate
    came within 0.1 of the equivalent set by
    ``limit_s``: the weights were not identifiable, the motion was), ``same commands`` (not
    that, but at some update the estimate's first commands were the observed ones over the
    window, to ``EQUIV_U_TOL``: it plans another tail, which the data do not show), or
    ``estimate off`` (neither: the estimate predicts another motion than the data show)."""
    from collections import Counter

    from aimpc_drake.simulate import run_closed_loop
    from aimpc_drake.systems.estimator import STATUS_NAMES
    from aimpc_drake.formulations.imputation import (EQUIV_U_TOL, nv_mpc_first_input,
                                                     observed_command)
    from aimpc_drake.tracking import EQUIV_STEPS, equivalent_sets

    designs = {}
    for r in recs:
        if r.get("kind") == "weights" and r["label"] == label and "error" not in r:
            tr = r["tracking"][0]
            if tr["switched"] and tr["t_switch"] <= DURATION_S - OBSERVABLE_S + 1e-9 and (
                    tr["delay_s"] is None or tr["delay_s"] > limit_s + 1e-9):
                designs[r["id"]] = r
    codes, on_bound, steps = Counter(), 0, 0
    soft_total = [0, 0]
    pairs, verdicts = Counter(), Counter()
    widths, per_switch = [], []
    for sid, r in sorted(designs.items()):
        # a weight-switch scenario i is drawn alike for every n > i
        sc = build(draw_switching(seed, int(sid[2:]), int(sid[2:]) + 1), label)
        run = run_closed_loop(sc, LABELS[label][0], backend="bnb", hindrance=False,
                              time_limit_s=STEP_TIME_LIMIT_S)
        t_sw = r["tracking"][0]["t_switch"]
        q1 = NATURES[r["after"]]
        st = run.estimator_status[0]
        made = run.alpha_t - sc.dt_s
        inside = (made >= t_sw - 1e-9) & (made <= t_sw + limit_s + 1e-9)
        codes.update(STATUS_NAMES[int(c)] for c, ok in zip(st[:, 0], inside) if ok)
        ot, nv_obs, ego_obs = run.observations()
        sets = dict(equivalent_sets(sc, 0, ot, nv_obs[0], ego_obs, t_sw, q1,
                                    until=t_sw + limit_s))
        used = bound = skipped = 0
        w, hit, same_u = [], False, False
        spec = sc.nvs[0]
        s_ref0 = float(nv_obs[0, 0, 0] - spec.v_ref * ot[0])
        for tk, ak in zip(made[inside], run.alpha[0][inside]):
            S = next((v for m, v in sets.items() if abs(m - tk) < 1e-6), None)
            if S is None or not S.steps:
                continue
            w.append(S.extent())
            hit = hit or S.distance(ak) <= 0.1 + 1e-9 or float(np.max(np.abs(ak - q1))) <= 0.1
            # the weaker test: the estimate's first commands are the observed ones
            js = [j for j in range(len(ot) - 1) if t_sw - 1e-9 <= ot[j]
                  and ot[j] + sc.dt_s <= tk + 1e-9][-EQUIV_STEPS:]
            errs = [abs(nv_mpc_first_input(nv_obs[0, j], ot[j], ak, sc.vehicle, sc.dt_s,
                                           sc.nv_mpc.T, spec.v_ref, s_ref0, ego_obs[j],
                                           keepout=(sc.nv_mpc.ellipse_a_m,
                                                    sc.nv_mpc.ellipse_b_lanes),
                                           nv_lane=spec.lane)
                        - observed_command(nv_obs[0, j], nv_obs[0, j + 1], sc.vehicle,
                                           sc.dt_s)) for j in js]
            same_u = same_u or (bool(errs) and np.all(np.asarray(errs) <= EQUIV_U_TOL))
        last = sets.get(max(sets)) if sets else None
        if last is not None:
            used, bound, skipped = last.steps, last.on_bound, last.skipped
        # steps the hard model cannot give (no keep-out side feasible): does the softened
        # model, with the new weights, give the NV's command?
        soft_steps = soft_ok = 0
        for j in range(len(ot) - 1):
            if not (t_sw - 1e-9 <= ot[j] and ot[j] + sc.dt_s <= t_sw + limit_s + 1e-9):
                continue
            kw = dict(keepout=(sc.nv_mpc.ellipse_a_m, sc.nv_mpc.ellipse_b_lanes),
                      nv_lane=spec.lane)
            args = (nv_obs[0, j], ot[j], q1, sc.vehicle, sc.dt_s, sc.nv_mpc.T, spec.v_ref,
                    s_ref0, ego_obs[j])
            if np.isfinite(nv_mpc_first_input(*args, **kw)):
                continue
            soft_steps += 1
            u_soft = nv_mpc_first_input(*args, **kw, soft_keepout=True,
                                        slack_weight=sc.nv_mpc.ego_slack_weight)
            soft_ok += bool(abs(u_soft - observed_command(nv_obs[0, j], nv_obs[0, j + 1],
                                                          sc.vehicle, sc.dt_s)) <= EQUIV_U_TOL)
        soft_total[0] += soft_ok
        soft_total[1] += soft_steps
        for tk in ot:
            if t_sw - 1e-9 <= tk < t_sw + limit_s - 1e-9:
                j = int(np.argmin(np.abs(run.t - tk)))
                u, v = run.nv_u[0, j], run.nv[0, j, 1]
                veh = sc.vehicle
                steps += 1
                on_bound += bool(u >= veh.u_max(max(v, 0.0)) - 1e-3
                                 or u <= veh.u_min_m_s2 + 1e-3)
        verdict = (("softened keep-out" if soft_ok else "not modelled") if not w
                   else "equivalent" if hit else "same commands" if same_u else "estimate off")
        verdicts[verdict] += 1
        widths += w
        pairs[f"{r['before']}->{r['after']}"] += 1
        per_switch.append({"id": sid, "pair": f"{r['before']}->{r['after']}",
                           "trigger": r["trigger"], "t_switch": t_sw,
                           "delay_s": r["tracking"][0]["delay_s"], "verdict": verdict,
                           "set_width_median": float(np.median(w)) if w else None,
                           "softened_steps_explained": [soft_ok, soft_steps],
                           "delay_ident_s": r["tracking"][0].get("delay_ident_s"),
                           "last_window_steps_used_on_bound_skipped": [used, bound, skipped]})
    return {"label": label, "runs": len(designs), "limit_s": limit_s, "pairs": dict(pairs),
            "verdicts": dict(verdicts),
            "estimator_status_in_limit": dict(codes),
            "nv_command_on_a_bound_in_limit": [on_bound, steps],
            "softened_steps_explained_in_limit": soft_total,
            "equivalent_set_width": {"instants": len(widths),
                                     "median": float(np.median(widths)) if widths else None,
                                     "over_0.2": int(np.sum(np.asarray(widths) > 0.2))},
            "switches": per_switch}


def calibrate(n: int, threshold: float = 0.5, ratio: float = 3.0) -> dict:
    """The change detector's statistic on ``n`` non-switching random scenarios, logged with an
    infinite threshold (so it never fires): the share of estimator steps in which it exceeds
    ``threshold`` alone, and in which it also jumps (> ``ratio`` x the previous update's), per
    fit.  The defaults of ``estimator.change_threshold_m_s2`` / ``change_ratio`` are chosen on
    this."""
    from aimpc_drake.simulate import run_closed_loop

    out = {}
    for fit in ("window", "receding"):
        stats, steps = [], 0
        for i in range(n):
            d = draw_random(i)
            data = {**d["scenario"], "estimator": {"fit": fit, "change": "shrink",
                                                   "change_threshold_m_s2": 1e6}}
            sc = build({"scenario": data}, "aimpc")
            r = run_closed_loop(sc, "aimpc", backend="bnb", hindrance=False,
                                time_limit_s=STEP_TIME_LIMIT_S)
            x = r.estimator_status[0][:, 3]
            steps += len(x)
            stats.append(x)
        exceed = sum(int(np.sum(x > threshold)) for x in stats)
        jumps = sum(int(np.sum((x[1:] > threshold) & np.isfinite(x[:-1])
                               & (x[1:] > ratio * x[:-1]))) for x in stats)
        out[fit] = {"scenarios": n, "steps": steps, "exceed": exceed, "jumps": jumps,
                    "exceed_pct": 100.0 * exceed / steps, "jump_pct": 100.0 * jumps / steps}
    return {"threshold_m_s2": threshold, "ratio": ratio, **out}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--n", type=int, default=300, help="weight-switch scenarios (default 300)")
    p.add_argument("--n-random", type=int, default=60,
                   help="non-switching random scenarios (default 60)")
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--quick", action="store_true", help="36 + 6 + 6 scenarios")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--labels", default=",".join(LABELS), help="methods to run (LABELS)")
    p.add_argument("--ids", type=Path, default=None,
                   help="run only the scenarios whose ids this file lists (one a line)")
    p.add_argument("--summary-only", action="store_true")
    p.add_argument("--why-late", metavar="LABEL", default=None,
                   help="re-run LABEL's switches not tracked within 2.4 s and count the "
                        "estimator's statuses after the switch (writes OUT/why_late_LABEL.json)")
    p.add_argument("--calibrate", metavar="N", type=int, default=None,
                   help="the change detector's statistic on N non-switching random scenarios "
                        "(writes OUT/calibration.json)")
    args = p.parse_args(argv)
    if args.calibrate is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        c = calibrate(args.calibrate)
        (args.out / "calibration.json").write_text(json.dumps(c, indent=1))
        print(json.dumps(c, indent=1))
        return 0
    if args.quick:
        args.n, args.n_random = 36, 6
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runs.jsonl"
    labels = [x for x in args.labels.split(",") if x]
    bad = sorted(set(labels) - set(LABELS))
    if bad:
        p.error(f"--labels: unknown {', '.join(bad)}; allowed {', '.join(LABELS)}")
    if not args.summary_only and args.why_late is None:
        n_model = max(1, args.n // 10) if not args.quick else 6
        designs = [draw_switching(args.seed, i, args.n) for i in range(args.n + n_model)]
        designs += [draw_random(i) for i in range(args.n_random)]
        (args.out / "scenarios").mkdir(exist_ok=True)
        for d in designs:
            f = args.out / "scenarios" / f"{d['id']}.yaml"
            if not f.exists():
                f.write_text(yaml.safe_dump(d["scenario"], sort_keys=False))
        if args.ids is not None:
            keep = set(args.ids.read_text().split())
            designs = [d for d in designs if d["id"] in keep]
        done = _done(path)
        jobs = [(d, lb) for d in designs for lb in labels if (d["id"], lb) not in done
                and not (d["kind"] == "none" and lb not in TRACKERS)
                and not (d["kind"] == "model" and lb == "oracle-tracking")]
        print(f"{len(done)} runs done, {len(jobs)} to go", file=sys.stderr)
        t0 = time.perf_counter()
        from aimpc_drake.sweep.engine import map_loops
        it = map_loops(run_one, jobs, args.workers)
        with open(path, "a") as fh:
            for k, rec in enumerate(it):
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                if (k + 1) % 50 == 0:
                    print(f"{k + 1}/{len(jobs)} runs, {time.perf_counter() - t0:.0f} s",
                          file=sys.stderr)
    recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    if args.why_late is not None:
        if args.why_late not in TRACKERS:
            p.error(f"--why-late: one of {', '.join(TRACKERS)}")
        w = why_late(recs, args.why_late, args.seed)
        (args.out / f"why_late_{args.why_late}.json").write_text(json.dumps(w, indent=1))
        print(json.dumps(w, indent=1))
        return 0
    s = summarise(recs)
    present = tuple(lb for lb in FIGURE_LABELS if any(r.get("label") == lb for r in recs))
    s["figure_scenario"] = (figure(recs, args.out / "tracking.png", present)
                            if len(present) >= 2 else None)
    (args.out / "summary.json").write_text(json.dumps(s, indent=1))
    (args.out / "tables.md").write_text(tables(s))
    print(tables(s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
