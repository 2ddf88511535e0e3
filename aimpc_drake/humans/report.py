"""The human-prediction benchmark's summary: pooled error statistics, paired by-run comparisons
(the sweep's sign test and bootstrap, ``aimpc_drake.sweep.report``) and the fits' statuses."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from scipy import stats as sps

from ..params import HumansParams, SweepStats
from ..sweep.report import bootstrap_mean, sign_test, wilson
from .benchmark import MODELS

LABELS = {
    "cv": "constant velocity",
    "ca": "constant acceleration",
    "mpc_equal": "MPC, equal weights",
    "mpc_window": "MPC, window fit",
    "mpc_receding": "MPC, receding fit",
    "mpc_authors": "MPC, the authors' fit",
    "mpc_people": "MPC, people model (v_ref = own speed, 5 m keep-out)",
}
RECOMMENDED = "mpc_people"


def _stats(e: np.ndarray) -> dict:
    a = np.abs(e[np.isfinite(e)])
    if a.size == 0:
        return {"n": 0, "median": None, "p90": None, "bias": None}
    return {"n": int(a.size), "median": float(np.median(a)), "p90": float(np.percentile(a, 90)),
            "bias": float(np.median(e[np.isfinite(e)]))}


def summarise(runs: dict, hp: HumansParams = HumansParams(), st: SweepStats = SweepStats(),
              reference: str = RECOMMENDED) -> dict:
    """``runs``: {run name: :func:`~aimpc_drake.humans.benchmark.predict_run` result}."""
    models = [m for m in MODELS if any(m in r["err"] for r in runs.values())]
    hz = [f"{h:g}" for h in hp.horizons_s]
    pooled = {}
    for m in models:
        E = [r["err"][m] for r in runs.values() if m in r["err"] and r["origins"]]
        E = np.vstack(E) if E else np.zeros((0, len(hz)))
        pooled[m] = {h: _stats(E[:, j]) for j, h in enumerate(hz)}
    per_run = {m: {name: [None if not np.isfinite(x) else float(x) for x in
                          np.nanmedian(np.abs(r["err"][m]), axis=0)]
                   for name, r in runs.items() if m in r["err"] and r["origins"]
                   and np.any(np.isfinite(r["err"][m]))}
               for m in models}
    paired = {}
    if reference in models:
        for m in models:
            if m == reference:
                continue
            paired[m] = {}
            for j, h in enumerate(hz):
                w = t = l = 0
                diffs = []
                for name, ref in per_run[reference].items():
                    other = per_run[m].get(name)
                    if other is None or ref[j] is None or other[j] is None:
                        continue
                    a, b = ref[j], other[j]
                    diffs.append(a - b)
                    if abs(a - b) <= st.tie_rel_tol * max(abs(a), abs(b), 1.0):
                        t += 1
                    elif a < b:
                        w += 1
                    else:
                        l += 1
                mean, lo, hi, n = bootstrap_mean(diffs, st)
                share = wilson(w, w + l, st.confidence)
                paired[m][h] = {"wins": w, "ties": t, "losses": l, "p": sign_test(w, l),
                                "win_share": share[0], "win_share_ci": [share[1], share[2]],
                                "mean_diff_m": mean, "mean_diff_ci": [lo, hi], "runs": n}
    status = {}
    for key in ("window_status", "receding_status"):
        c = Counter(s for r in runs.values() for s in r.get(key, []))
        n = sum(c.values())
        status[key] = {k: {"count": v, "share": wilson(v, n, st.confidence)[0],
                           "ci": list(wilson(v, n, st.confidence)[1:])}
                       for k, v in sorted(c.items())}
    pairs = [p for r in runs.values() for p in r.get("alpha_pairs", [])]
    relation = None
    if len(pairs) >= 3:
        au = np.array([p[0] for p in pairs]) / 100.0
        win = np.array([p[1] for p in pairs])
        rho = sps.spearmanr(au[:, 1], win[:, 2])
        relation = {"windows": len(pairs),
                    "authors_accel_median": float(np.median(au[:, 1])),
                    "window_alpha_median": np.median(win, axis=0).tolist(),
                    "spearman_accel": float(rho.statistic), "spearman_p": float(rho.pvalue),
                    "abs_diff_accel_median": float(np.median(np.abs(au[:, 1] - win[:, 2])))}
    vrefs = [v for r in runs.values() for v in r.get("people_vref", [])]
    return {"runs": len(runs), "origins": int(sum(r["origins"] for r in runs.values())),
            "horizons_s": list(hp.horizons_s), "models": models, "pooled": pooled,
            "per_run_median": per_run, "reference": reference, "paired": paired,
            "status": status, "alpha_relation": relation,
            "people_vref": ({"median": float(np.median(vrefs)),
                             "p10": float(np.percentile(vrefs, 10)),
                             "p90": float(np.percentile(vrefs, 90))} if vrefs else {})}


def _f(x, d=2):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}f}"


def format_markdown(s: dict) -> str:
    hz = [f"{h:g}" for h in s["horizons_s"]]
    lines = [f"{s['runs']} runs, {s['origins']} prediction origins; error of the predicted "
             f"NV position, |prediction - log| [m]", "",
             "| model | " + " | ".join(f"+{h} s median / p90" for h in hz)
             + f" | bias at +{hz[1]} s |", "|---|" + "---|" * (len(hz) + 1)]
    for m in s["models"]:
        p = s["pooled"][m]
        lines.append(f"| {LABELS.get(m, m)} | " + " | ".join(
            f"{_f(p[h]['median'])} / {_f(p[h]['p90'])}" for h in hz)
            + f" | {_f(p[hz[1]]['bias'], 2)} |")
    if s["paired"]:
        ref = LABELS.get(s["reference"], s["reference"])
        lines += ["", f"Paired by run ({ref} against each model; per-run median error; win = "
                      f"lower): wins-ties-losses, sign-test p, mean difference of the per-run "
                      f"medians [m] with its 95 % bootstrap interval", "",
                  "| against | " + " | ".join(f"+{h} s" for h in hz) + " |",
                  "|---|" + "---|" * len(hz)]
        for m, by_h in s["paired"].items():
            cells = []
            for h in hz:
                c = by_h[h]
                ci = c["mean_diff_ci"]
                p = _f(c["p"], 3) if c["p"] is None or c["p"] >= 1e-3 else f"{c['p']:.0e}"
                cells.append(f"{c['wins']}-{c['ties']}-{c['losses']}, p = {p}, "
                             f"{_f(c['mean_diff_m'])} [{_f(ci[0])}, {_f(ci[1])}]")
            lines.append(f"| {LABELS.get(m, m)} | " + " | ".join(cells) + " |")
    for key, name in (("window_status", "window fit"), ("receding_status", "receding fit")):
        c = s["status"].get(key)
        if c:
            lines += ["", f"Status of the {name} on the human windows: " + ", ".join(
                f"{k} {v['share'] * 100:.1f} % ({v['count']})" for k, v in c.items())]
    rel = s.get("alpha_relation")
    if rel:
        med = ", ".join(f"{x:.2f}" for x in rel["window_alpha_median"])
        lines += ["", f"The authors' weights and the window fit's on the same {rel['windows']} "
                      f"origins: authors' acceleration share median "
                      f"{rel['authors_accel_median']:.2f}, the window fit's (alpha_s, alpha_v, "
                      f"alpha_a) median ({med}); "
                      f"Spearman rank correlation of the two acceleration weights "
                      f"{rel['spearman_accel']:.2f} (p = {rel['spearman_p']:.2g}), median "
                      f"|difference| {rel['abs_diff_accel_median']:.2f}"]
    if s.get("people_vref"):
        v = s["people_vref"]
        lines += ["", f"Reference speed the people model imputed [m/s]: median {v['median']:.2f} "
                      f"(p10 {v['p10']:.2f}, p90 {v['p90']:.2f})"]
    return "\n".join(lines)
