"""The sweep's report: rates with Wilson intervals, means with bootstrap intervals, paired sign
tests, and where the methods fail to merge.

* **Rates** (merge, ahead, behind, collision, off the ramp, stuck, runs with a step not solved to
  a proven optimum) are over a method's completed runs, with the Wilson score interval.
* **Means** of per-run measures have a percentile bootstrap interval (:class:`SweepStats`).
* **Paired comparisons** take the reference method (aiMPC) and each other method on the
  scenarios both completed: a win, tie or loss per scenario and measure, and a two-sided sign
  test (exact binomial on wins against losses, ties left out).
* **Solve times** are pooled over every MIQP step of the method: median, p95, max.

Failed rows are counted per method and left out of every rate.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from typing import Any, Iterable, Mapping

import numpy as np
from scipy import stats as sps

from ..params import SweepStats

RATES = (  # name, predicate on a completed row
    ("merged", lambda r: bool(r.get("merged"))),
    ("ahead", lambda r: r.get("outcome") == "ahead"),
    ("behind", lambda r: r.get("outcome") == "behind"),
    ("between", lambda r: r.get("outcome") == "between"),   # K NVs: into a gap between two
    ("collision", lambda r: bool(r.get("collision"))),
    ("off_ramp", lambda r: bool(r.get("ran_off_ramp"))),
    ("stuck", lambda r: r.get("outcome") == "stuck"),
    ("non_optimal_step", lambda r: (r.get("steps_not_optimal") or 0) > 0),
)
# Per-run measures summarised by their mean (None values left out), and which way is better.
MEANS = {
    "nv_hindrance_m": "lower", "nv_cost_increase": "lower", "ego_rms_jerk": "lower",
    "ego_max_jerk": "lower", "merge_time_s": "lower", "min_gap_m": "higher",
    "min_time_headway_s": "higher", "min_ttc_s": "higher", "imputation_error_final": "lower",
}
PAIRED = ("merged", "collision", "ego_rms_jerk", "ego_max_jerk", "nv_cost_increase",
          "min_time_headway_s")
MAX_EXAMPLES = 10  # failing scenarios listed per method in the report
# Row columns that are provenance or bookkeeping, not measures.
NOT_MEASURES = {
    "index", "seed", "time_limit_s", "wall_s", "cpu_s", "worker_builds", "steps", "steps_optimal",
    "steps_not_optimal", "solve_ms_p50", "solve_ms_p95", "solve_ms_max", "nv_travel_m",
    "merged", "collision", "ran_off_ramp", "alpha_final[0]", "alpha_final[1]", "alpha_final[2]",
    "imputation_error_mean", "n_nv", "merge_slot",
}


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float | None, float | None,
                                                              float | None]:
    """(rate, low, high): the Wilson score interval for k successes in n trials."""
    if n == 0:
        return None, None, None
    z = float(sps.norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_mean(x: Iterable[float], st: SweepStats = SweepStats()
                   ) -> tuple[float | None, float | None, float | None, int]:
    """(mean, low, high, n): percentile bootstrap interval of the mean."""
    a = np.asarray([v for v in x if v is not None and math.isfinite(v)], float)
    n = a.size
    if n == 0:
        return None, None, None, 0
    if n == 1:
        return float(a[0]), None, None, 1
    rng = np.random.default_rng(st.bootstrap_seed)
    means = np.empty(st.bootstrap_resamples)
    chunk = max(1, int(2e6 // n))
    for s in range(0, st.bootstrap_resamples, chunk):
        m = min(chunk, st.bootstrap_resamples - s)
        means[s:s + m] = a[rng.integers(0, n, size=(m, n))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - st.confidence) / 2, (1 + st.confidence) / 2])
    return float(a.mean()), float(lo), float(hi), int(n)


def sign_test(wins: int, losses: int) -> float | None:
    """Two-sided exact sign test p-value (ties excluded); None without untied pairs."""
    if wins + losses == 0:
        return None
    return float(sps.binomtest(wins, wins + losses, 0.5).pvalue)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def measure_columns(rows: list[Mapping[str, Any]]) -> list[str]:
    """The known mean measures, then any other numeric metric column (e.g. one a later module
    adds to the metrics), in a stable order."""
    seen = set()
    for r in rows:
        for k, v in r.items():
            if (_is_num(v) and not k.startswith("p.") and k not in NOT_MEASURES
                    and not k.endswith("]")):   # per-NV [i] columns: in the totals
                seen.add(k)
    return [k for k in MEANS if k in seen] + sorted(seen - set(MEANS))


def _compare(a, b, name: str, tol: float) -> int | None:
    """+1 if the reference value a is better than b, -1 if worse, 0 tie, None not comparable."""
    if name in ("merged", "collision"):
        if a is None or b is None:
            return None
        a, b = bool(a), bool(b)
        better = (a and not b) if name == "merged" else (b and not a)
        worse = (b and not a) if name == "merged" else (a and not b)
        return 1 if better else -1 if worse else 0
    if not (_is_num(a) and _is_num(b)):
        return None
    if abs(a - b) <= tol * max(abs(a), abs(b), 1.0):
        return 0
    lower_better = MEANS.get(name, "lower") == "lower"
    return 1 if (a < b) == lower_better else -1


def _rates(rows: list[Mapping[str, Any]]):
    """The rates that apply: "between" only where a row has K > 1 NVs (the single-NV reports
    keep the rates they always had)."""
    many = any((r.get("n_nv") or 1) > 1 for r in rows)
    return [(n, p) for n, p in RATES if n != "between" or many]


def _n_nv(r: Mapping[str, Any]) -> int:
    return int(r.get("n_nv") or 1)   # rows without n_nv: one NV


def method_entry(rs: list[Mapping[str, Any]], measures: list[str], rates,
                 st: SweepStats) -> dict[str, Any]:
    """One method's report over its rows ``rs``: counts, rates (Wilson), means (bootstrap) with
    min / p5 / median / max, solve times."""
    ok = [r for r in rs if r.get("status") == "ok"]
    entry: dict[str, Any] = {"rows": len(rs), "runs": len(ok), "failed": len(rs) - len(ok)}
    errors = Counter(str(r.get("error") or "").split("\n")[0][:120]
                     for r in rs if r.get("status") != "ok")
    entry["failure_reasons"] = dict(errors.most_common(5))
    entry["rates"] = {}
    for name, pred in rates:
        k = sum(1 for r in ok if pred(r))
        p, lo, hi = wilson(k, len(ok), st.confidence)
        entry["rates"][name] = {"k": k, "n": len(ok), "rate": p, "low": lo, "high": hi}
    steps = sum(int(r.get("steps") or 0) for r in ok)
    bad = sum(int(r.get("steps_not_optimal") or 0) for r in ok)
    entry["steps"] = {"total": steps, "not_optimal": bad}
    entry["means"] = {}
    for name in measures:
        mean, lo, hi, n = bootstrap_mean((r.get(name) for r in ok), st)
        if n == 0:
            continue
        vals = np.asarray([r[name] for r in ok if _is_num(r.get(name))], float)
        entry["means"][name] = {"mean": mean, "low": lo, "high": hi, "n": n,
                                "min": float(vals.min()), "p05": float(np.quantile(vals, .05)),
                                "median": float(np.median(vals)), "max": float(vals.max())}
    times = np.asarray([t for r in ok for t in (r.get("solve_ms") or [])], float)
    entry["solve_ms"] = ({"p50": float(np.median(times)),
                          "p95": float(np.percentile(times, 95)),
                          "max": float(times.max()), "n": int(times.size)}
                         if times.size else None)
    return entry


def summarize(rows: list[Mapping[str, Any]], methods: list[str] | None = None,
              reference: str = "aimpc", st: SweepStats = SweepStats()) -> dict[str, Any]:
    """The report of a sweep's rows (a JSON-able dict).  Rows of more than one K (number of
    NVs) add ``by_n_nv``: per K and method, the same entry over that K's rows."""
    by_method: dict[str, list] = defaultdict(list)
    for r in rows:
        by_method[r["method"]].append(r)
    methods = methods or sorted(by_method, key=lambda m: (m != reference, m))
    ok_rows = [r for r in rows if r.get("status") == "ok"]
    measures = measure_columns(ok_rows)
    rates = _rates(rows)
    out: dict[str, Any] = {"confidence": st.confidence, "reference": reference,
                           "scenarios": len({r["scenario_id"] for r in rows}), "methods": {}}
    for m in methods:
        out["methods"][m] = method_entry(by_method.get(m, []), measures, rates, st)
    ks = sorted({_n_nv(r) for r in rows})
    if len(ks) > 1:
        out["by_n_nv"] = {
            str(k): {"scenarios": len({r["scenario_id"] for r in rows if _n_nv(r) == k}),
                     "methods": {m: method_entry([r for r in by_method.get(m, [])
                                                  if _n_nv(r) == k], measures, rates, st)
                                 for m in methods}}
            for k in ks}
    out["paired"] = paired(rows, reference, methods, st)
    out["failure_region"] = failure_region(rows, reference, methods, st)
    return out


def _index(rows, method):
    return {r["scenario_id"]: r for r in rows
            if r["method"] == method and r.get("status") == "ok"}


def paired(rows, reference: str, methods: list[str], st: SweepStats) -> dict[str, Any]:
    ref = _index(rows, reference)
    out = {}
    for m in methods:
        if m == reference:
            continue
        other = _index(rows, m)
        common = sorted(set(ref) & set(other))
        entry = {"scenarios": len(common)}
        for name in PAIRED:
            w = t = l = 0
            diffs = []
            for sid in common:
                a, b = ref[sid].get(name), other[sid].get(name)
                c = _compare(a, b, name, st.tie_rel_tol)
                if c is None:
                    continue
                w, t, l = w + (c > 0), t + (c == 0), l + (c < 0)
                if _is_num(a) and _is_num(b):
                    diffs.append(a - b)
            if w + t + l == 0:
                continue
            entry[name] = {"wins": w, "ties": t, "losses": l, "sign_test_p": sign_test(w, l),
                           "median_diff": float(np.median(diffs)) if diffs else None}
        out[m] = entry
    return out


def _bins(values, edges):
    return np.digitize(values, edges[1:-1])


def failure_region(rows, reference: str, methods: list[str], st: SweepStats) -> dict[str, Any]:
    """Where each method is unable to merge, and what the reference does on those scenarios;
    failure rates binned by relative speed (NV minus ego) and by offset."""
    ref = _index(rows, reference)
    out: dict[str, Any] = {}
    rel_edges = [-np.inf, -5, -2, 0, 2, 5, np.inf]
    off_edges = [-np.inf, -10, -5, 0, 5, 10, np.inf]
    for m in methods:
        idx = _index(rows, m)
        fails = [r for r in idx.values() if not r.get("merged")]
        entry: dict[str, Any] = {"runs": len(idx), "not_merged": len(fails)}
        both = [sid for sid in (r["scenario_id"] for r in fails) if sid in ref]
        if m != reference:
            k = sum(1 for sid in both if ref[sid].get("merged"))
            p, lo, hi = wilson(k, len(both), st.confidence)
            entry[f"{reference}_merges_there"] = {"k": k, "n": len(both), "rate": p,
                                                  "low": lo, "high": hi}
        if idx:
            rs = list(idx.values())
            rel = np.asarray([r["p.initial.nv_v0_m_s"] - r["p.initial.ego_v0_m_s"] for r in rs])
            off = np.asarray([r["p.initial.nv_offset_m"] for r in rs])
            failed = np.asarray([not r.get("merged") for r in rs])
            table = {}
            for rb, (lo_, hi_) in enumerate(zip(rel_edges[:-1], rel_edges[1:])):
                for ob, (olo, ohi) in enumerate(zip(off_edges[:-1], off_edges[1:])):
                    sel = (_bins(rel, rel_edges) == rb) & (_bins(off, off_edges) == ob)
                    if sel.any():
                        table[f"dv[{lo_:g},{hi_:g})|off[{olo:g},{ohi:g})"] = [
                            int(failed[sel].sum()), int(sel.sum())]
            entry["by_rel_speed_and_offset"] = table
            if fails:
                entry["examples"] = [
                    {"scenario_id": r["scenario_id"], "outcome": r.get("outcome"),
                     "ego_v0_m_s": r.get("p.initial.ego_v0_m_s"),
                     "nv_v0_m_s": r.get("p.initial.nv_v0_m_s"),
                     "nv_offset_m": r.get("p.initial.nv_offset_m"),
                     "nv_q": [r.get(f"p.nv_mpc.q[{i}]") for i in range(3)]}
                    for r in sorted(fails, key=lambda r: r.get("index") or 0)[:MAX_EXAMPLES]]
                f_rel = np.asarray([r["p.initial.nv_v0_m_s"] - r["p.initial.ego_v0_m_s"]
                                    for r in fails])
                entry["rel_speed_of_failures"] = {"min": float(f_rel.min()),
                                                  "median": float(np.median(f_rel)),
                                                  "max": float(f_rel.max())}
        out[m] = entry
    return out


def _ci(x: Mapping | None, pct: bool = False, digits: int = 2) -> str:
    if not x or x.get("rate", x.get("mean")) is None:
        return "n/a"
    v = x.get("rate", x.get("mean"))
    lo, hi = x.get("low"), x.get("high")
    if pct:
        s = f"{100 * v:.1f} %"
        return s if lo is None else f"{s} [{100 * lo:.1f}, {100 * hi:.1f}]"
    s = f"{v:.{digits}f}"
    return s if lo is None else f"{s} [{lo:.{digits}f}, {hi:.{digits}f}]"


def format_text(summary: Mapping[str, Any]) -> str:
    """The summary as plain-text tables (what ``aimpc sweep`` prints)."""
    conf = int(round(100 * summary["confidence"]))
    lines = [f"{summary['scenarios']} scenarios; {conf} % intervals (Wilson for rates, "
             f"bootstrap for means)"]
    for m, e in summary["methods"].items():
        lines.append(f"\n{m}: {e['runs']} runs, {e['failed']} failed")
        for reason, n in e["failure_reasons"].items():
            lines.append(f"  failed x{n}: {reason}")
        for n, r in e["rates"].items():
            lines.append(f"  {n:<22} {r['k']:>6}/{r['n']:<6} {_ci(r, pct=True)}")
        s = e["steps"]
        lines.append(f"  {'steps not optimal':<22} {s['not_optimal']:>6}/{s['total']}")
        for n, x in e["means"].items():
            lines.append(f"  {n:<22} mean {_ci(x)}  (min {x['min']:.2f}, median "
                         f"{x['median']:.2f}, max {x['max']:.2f}; n {x['n']})")
        if e["solve_ms"]:
            t = e["solve_ms"]
            lines.append(f"  {'solve time [ms]':<22} p50 {t['p50']:.1f}, p95 {t['p95']:.1f}, "
                         f"max {t['max']:.1f} over {t['n']} steps")
    for k, g in (summary.get("by_n_nv") or {}).items():
        lines.append(f"\nK = {k} NVs ({g['scenarios']} scenarios):")
        for m, e in g["methods"].items():
            shares = ", ".join(f"{n} {_ci(r, pct=True)}" for n, r in e["rates"].items()
                               if n in ("merged", "between", "collision", "stuck"))
            lines.append(f"  {m:<12} {e['runs']:>5} runs: {shares}")
    ref = summary["reference"]
    for m, e in summary["paired"].items():
        lines.append(f"\npaired {ref} vs {m} on {e['scenarios']} scenarios "
                     f"(wins/ties/losses for {ref}; sign test p):")
        for n in PAIRED:
            if n in e:
                x = e[n]
                p = "n/a" if x["sign_test_p"] is None else f"{x['sign_test_p']:.2g}"
                md = "" if x["median_diff"] is None else f", median diff {x['median_diff']:.3g}"
                lines.append(f"  {n:<20} {x['wins']:>5}/{x['ties']:>5}/{x['losses']:>5}  "
                             f"p = {p}{md}")
    for m, e in summary["failure_region"].items():
        if not e["not_merged"]:
            lines.append(f"\n{m}: no failures (merges in all {e['runs']} runs)")
        elif f"{ref}_merges_there" in e:
            x = e[f"{ref}_merges_there"]
            lines.append(f"\n{m} unable to merge in {e['not_merged']}/{e['runs']}; {ref} merges "
                         f"in {x['k']}/{x['n']} of those ({_ci(x, pct=True)})")
        else:
            lines.append(f"\n{m} unable to merge in {e['not_merged']}/{e['runs']}")
    return "\n".join(lines)
