"""Does adaptation cause the gains?  A paired attribution study.

Every scenario is run with every method, so differences between methods are paired (same
initial state, same NV):

* ``aimpc``        the joint MIQP with the online-imputed NV weights (the paper's method);
* ``oracle``       the joint MIQP given the NV's TRUE weights from t = 0 (perfect adaptation);
* ``nonadaptive``  the joint MIQP with equal weights (1/3, 1/3, 1/3);
* ``fixed:1,0,0``, ``fixed:0,1,0``, ``fixed:0,0,1``  the joint MIQP with each corner of the
  weight simplex (any fixed belief about the NV);
* ``cv``, ``ca``   non-interactive constant-velocity / constant-acceleration predictions;
* ``aimpc+hold``, ``aimpc+discount``  aiMPC whose estimator holds / discounts (x 0.25) the
  estimate of a high-residual window instead of keeping it;
* ``aimpc+receding``  aiMPC whose estimator fits the receding-horizon inverse problem.

Scenarios: the paper's rows A, B, C and ``--random`` random ones (seeded): ego and NV initial
speeds uniform in [8, 14] m/s, NV offset uniform in [-10, 10] m, NV weights uniform on the
simplex (Dirichlet(1, 1, 1)); everything else the library defaults.

    python analysis/attribution.py --out results/attribution              # A, B, C + 30 random
    python analysis/attribution.py --random 4 --out /tmp/attr            # quick

Writes ``runs.jsonl`` (one line per run; resumable: existing (scenario, method) lines are
kept), ``summary.json`` and ``summary.md`` (the table of docs/attribution.md) into ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import time
from pathlib import Path

import numpy as np

from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop

METHODS = ("aimpc", "oracle", "nonadaptive", "fixed:1,0,0", "fixed:0,1,0", "fixed:0,0,1",
           "cv", "ca")
# Estimator variants of aiMPC (study labels -> scenario.estimator overrides): the fit policy
# for high-residual windows and the receding-horizon inverse problem.
VARIANTS = {"aimpc+hold": {"high_residual": "hold"},
            "aimpc+discount": {"high_residual": "discount"},
            "aimpc+receding": {"fit": "receding"}}
ALL = METHODS + tuple(VARIANTS)
PAPER_ROWS = ("A", "B", "C")


def scenarios(n_random: int, seed: int = 13):
    for name in PAPER_ROWS:
        yield name, load_scenario(name)
    rng = np.random.default_rng(seed)
    base = load_scenario("A")
    for i in range(n_random):
        ve, vn = rng.uniform(8.0, 14.0, 2)
        off = rng.uniform(-10.0, 10.0)
        q = rng.dirichlet(np.ones(3))
        q = q / q.sum()
        yield f"R{i:02d}", base.replace(
            name=f"R{i:02d}",
            initial={"ego_v0_m_s": float(ve), "nv_v0_m_s": float(vn),
                     "nv_offset_m": float(off)},
            nv_mpc={"q": tuple(float(x) for x in q)})


def outcome(m) -> str:
    if m.collision:
        return "collision"
    return m.merge_position if m.merged else "unable"


def one_run(sc, label: str, backend: str) -> dict:
    t0 = time.perf_counter()
    method = label
    if label in VARIANTS:
        method, sc = "aimpc", sc.replace(estimator=VARIANTS[label])
    with contextlib.redirect_stdout(io.StringIO()):
        r = run_closed_loop(sc, method, backend=backend, time_limit_s=5.0)
    js = r.to_json()
    m = r.metrics
    nv = js["nvs"][0]    # one NV in these studies
    pe = nv["nv_prediction_error"]
    return {"scenario": sc.name, "method": label, "q": list(sc.nvs[0].q),
            "ego_v0": sc.initial.ego_v0_m_s, "nv_v0": sc.nvs[0].v0_m_s,
            "offset": sc.nvs[0].offset_m,
            "outcome": outcome(m), "merge_time_s": m.merge_time_s,
            "rms_jerk": m.ego_rms_jerk, "max_jerk": m.ego_max_jerk,
            "hindrance_m": nv["hindrance_m"], "nv_cost_increase": nv["cost_increase"],
            "min_gap_m": m.min_gap_m,
            "pred_pos": {h: pe[h]["position_m"]["mean_abs"] for h in pe},
            "pred_speed": {h: pe[h]["speed_m_s"]["mean_abs"] for h in pe},
            "weight_error_mean": (nv["weight_error"] or {}).get("mean"),
            "status_counts": js["solver_status_counts"],
            "estimator_status_counts": nv["estimator_status_counts"],
            "wall_s": time.perf_counter() - t0}


def _med(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.median(xs)) if xs else None


def summarise(runs: list[dict]) -> dict:
    by = {(r["scenario"], r["method"]): r for r in runs}
    names = sorted({r["scenario"] for r in runs}, key=lambda s: (s not in PAPER_ROWS, s))
    done = {}
    for r in runs:
        done.setdefault(r["scenario"], set()).add(r["method"])
    full = max((len(v) for v in done.values()), default=0)
    # paired: only random scenarios run with every method
    rand = [n for n in names if n not in PAPER_ROWS and len(done[n]) == full]
    summary = {"paper_rows": {}, "random": {}, "n_random": len(rand)}
    for n in PAPER_ROWS:
        summary["paper_rows"][n] = {m: by[(n, m)] for m in ALL if (n, m) in by}
    for m in ALL:
        rs = [by[(n, m)] for n in rand if (n, m) in by]
        if not rs:
            continue
        ai = [by.get((r["scenario"], "aimpc")) for r in rs]
        same = [a is not None and a["outcome"] == r["outcome"]
                and abs(a["rms_jerk"] - r["rms_jerk"]) < 1e-6 for a, r in zip(ai, rs)]
        djerk = [r["rms_jerk"] - a["rms_jerk"] for a, r in zip(ai, rs) if a is not None]
        summary["random"][m] = {
            "runs": len(rs),
            "merged": sum(r["outcome"] in ("ahead", "behind") for r in rs),
            "unable": sum(r["outcome"] == "unable" for r in rs),
            "collisions": sum(r["outcome"] == "collision" for r in rs),
            "median_rms_jerk": _med(r["rms_jerk"] for r in rs),
            "median_max_jerk": _med(r["max_jerk"] for r in rs),
            "median_hindrance_m": _med(r["hindrance_m"] for r in rs),
            "median_nv_cost_increase": _med(r["nv_cost_increase"] for r in rs),
            "median_pred_pos_2.4": _med(r["pred_pos"]["2.4"] for r in rs),
            "median_pred_pos_4.8": _med(r["pred_pos"]["4.8"] for r in rs),
            "median_weight_error": _med(r["weight_error_mean"] for r in rs),
            "identical_to_aimpc": int(sum(same)),
            "median_rms_jerk_minus_aimpc": _med(djerk),
            "jerkier_than_aimpc": int(sum(d > 1e-6 for d in djerk)),
            "smoother_than_aimpc": int(sum(d < -1e-6 for d in djerk)),
        }
    # Estimator variants over ALL scenarios (paper rows and random), paired with aiMPC.
    summary["variants"] = {}
    for m in ("aimpc", *VARIANTS):
        rs = [(by.get((n, "aimpc")), by.get((n, m))) for n in names]
        rs = [(a, r) for a, r in rs if a is not None and r is not None]
        if not rs:
            continue
        summary["variants"][m] = {
            "runs": len(rs),
            "merged": sum(r["outcome"] in ("ahead", "behind") for _, r in rs),
            "collisions": sum(r["outcome"] == "collision" for _, r in rs),
            "median_weight_error": _med(r["weight_error_mean"] for _, r in rs),
            "median_pred_pos_2.4": _med(r["pred_pos"]["2.4"] for _, r in rs),
            "median_rms_jerk": _med(r["rms_jerk"] for _, r in rs),
            "lower_weight_error_than_aimpc": sum(
                r["weight_error_mean"] < a["weight_error_mean"] - 1e-6 for a, r in rs),
            "higher_weight_error_than_aimpc": sum(
                r["weight_error_mean"] > a["weight_error_mean"] + 1e-6 for a, r in rs),
            "smoother_than_aimpc": sum(r["rms_jerk"] < a["rms_jerk"] - 1e-6 for a, r in rs),
            "jerkier_than_aimpc": sum(r["rms_jerk"] > a["rms_jerk"] + 1e-6 for a, r in rs),
        }
    return summary


def _f(x, nd=2):
    return "n/a" if x is None else f"{x:.{nd}f}"


def markdown(summary: dict) -> str:
    lines = ["Paper rows (one run each):", "",
             "| row | method | outcome | RMS / peak jerk | hindrance [m] | NV cost incr. "
             "| pred. err. pos. +1.2/+2.4/+4.8 s [m] | weight err. (mean) |",
             "|---|---|---|---|---|---|---|---|"]
    for n, rows in summary["paper_rows"].items():
        for m, r in rows.items():
            p = r["pred_pos"]
            lines.append(f"| {n} | {m} | {r['outcome']} "
                         f"{'' if r['merge_time_s'] is None else _f(r['merge_time_s'], 1) + ' s'}"
                         f" | {_f(r['rms_jerk'])} / {_f(r['max_jerk'], 1)} "
                         f"| {_f(r['hindrance_m'])} | {_f(r['nv_cost_increase'])} "
                         f"| {_f(p['1.2'])} / {_f(p['2.4'])} / {_f(p['4.8'])} "
                         f"| {_f(r['weight_error_mean'])} |")
    n = summary["n_random"]
    lines += ["", f"Random scenarios ({n}, paired; medians over scenarios):", "",
              "| method | merged / unable / collision | RMS jerk | peak jerk | hindrance [m] "
              "| NV cost incr. | pred. err. pos. +2.4 / +4.8 s [m] | weight err. "
              "| same run as aiMPC | jerkier / smoother than aiMPC |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for m, s in summary["random"].items():
        lines.append(f"| {m} | {s['merged']} / {s['unable']} / {s['collisions']} "
                     f"| {_f(s['median_rms_jerk'])} | {_f(s['median_max_jerk'], 1)} "
                     f"| {_f(s['median_hindrance_m'])} | {_f(s['median_nv_cost_increase'])} "
                     f"| {_f(s['median_pred_pos_2.4'])} / {_f(s['median_pred_pos_4.8'])} "
                     f"| {_f(s['median_weight_error'])} | {s['identical_to_aimpc']} "
                     f"| {s['jerkier_than_aimpc']} / {s['smoother_than_aimpc']} |")
    lines += ["", "Estimator variants (all scenarios, paired with aiMPC = window fit, keep):", "",
              "| variant | runs | merged | collisions | weight err. (median of run means) "
              "| pred. err. pos. +2.4 s [m] | RMS jerk | lower / higher weight err. than aiMPC "
              "| smoother / jerkier than aiMPC |",
              "|---|---|---|---|---|---|---|---|---|"]
    for m, v in summary.get("variants", {}).items():
        lines.append(f"| {m} | {v['runs']} | {v['merged']} | {v['collisions']} "
                     f"| {_f(v['median_weight_error'])} | {_f(v['median_pred_pos_2.4'])} "
                     f"| {_f(v['median_rms_jerk'])} | {v['lower_weight_error_than_aimpc']} / "
                     f"{v['higher_weight_error_than_aimpc']} | {v['smoother_than_aimpc']} / "
                     f"{v['jerkier_than_aimpc']} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/attribution")
    ap.add_argument("--random", type=int, default=30)
    ap.add_argument("--backend", default="bnb")
    ap.add_argument("--methods", default=";".join(ALL),
                    help="';'-separated labels (default: all)")
    args = ap.parse_args(argv)
    methods = [m for m in args.methods.split(";") if m]
    bad = [m for m in methods if m not in ALL]
    if bad:
        ap.error(f"unknown method label(s) {bad}; allowed {';'.join(ALL)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "runs.jsonl"
    runs = []
    if path.exists():
        runs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    done = {(r["scenario"], r["method"]) for r in runs}
    with path.open("a") as fh:
        for name, sc in scenarios(args.random):
            for m in methods:
                if (name, m) in done:
                    continue
                rec = one_run(sc, m, args.backend)
                runs.append(rec)
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                print(f"{name} {m}: {rec['outcome']} jerk {rec['rms_jerk']:.2f} "
                      f"pred2.4 {rec['pred_pos']['2.4']} ({rec['wall_s']:.1f} s)", flush=True)
    summary = summarise(runs)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "summary.md").write_text(markdown(summary))
    print(markdown(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
