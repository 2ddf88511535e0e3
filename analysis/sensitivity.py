"""How robust are the paper's outcomes to what the paper does not state?

The paper gives each study's NV nature and the two initial speeds, but not the initial
longitudinal offset between the cars. This script re-runs every row of studies A, B and C over a
grid of NV offsets (and, optionally, initial speeds perturbed by +-1 m/s). For each row it reports
how often the paper's outcome holds, the outcome counts, collisions, and the median hindrance and
jerk. One parameter set is used throughout, the library's defaults.

    python analysis/sensitivity.py --out results/sensitivity            # offsets -10..10 m
    python analysis/sensitivity.py --quick --out /tmp/sens              # 5 offsets
    python analysis/sensitivity.py --speeds --out results/sensitivity   # plus speed +-1 m/s

It writes ``sensitivity.json`` and ``sensitivity.png`` (outcome against offset, one panel per
row) into ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
from collections import Counter
from pathlib import Path

import numpy as np

from aimpc_drake.params import load_scenario
from aimpc_drake.cli.reproduce import STUDIES
from aimpc_drake.simulate import run_closed_loop

PAPER = {("A", "cv"): "unable", ("A", "ca"): "unable", ("A", "aimpc"): "behind",
         ("B", "nonadaptive"): "ahead", ("B", "aimpc"): "ahead",
         ("C", "nonadaptive"): "unable", ("C", "aimpc"): "behind"}


def outcome(m) -> str:
    if m.collision:
        return "collision"
    return m.merge_position if m.merged else "unable"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/sensitivity")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--speeds", action="store_true", help="also perturb both speeds by +-1 m/s")
    ap.add_argument("--backend", default="bnb")
    ap.add_argument("--plot-only", action="store_true",
                    help="redraw sensitivity.png from the sensitivity.json in --out; run nothing")
    args = ap.parse_args(argv)
    if args.plot_only:
        src = Path(args.out) / "sensitivity.json"
        if not src.is_file():
            ap.error(f"--plot-only: {src} does not exist (run the study first)")
        _plot(json.loads(src.read_text()), Path(args.out) / "sensitivity.png")
        return 0
    offsets = np.linspace(-10, 10, 5 if args.quick else 21)
    dv = (-1.0, 0.0, 1.0) if args.speeds else (0.0,)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for study, methods in STUDIES.items():
        base = load_scenario(study)
        for method in methods:
            records = []
            for off, de, dn in itertools.product(offsets, dv, dv):
                sc = base.replace(initial={
                    "nv_offset_m": float(off),
                    "ego_v0_m_s": base.initial.ego_v0_m_s + de,
                    "nv_v0_m_s": base.nvs[0].v0_m_s + dn})
                with contextlib.redirect_stdout(io.StringIO()):
                    r = run_closed_loop(sc, method, backend=args.backend, time_limit_s=5.0)
                m = r.metrics
                records.append({"offset": float(off), "dv_ego": de, "dv_nv": dn,
                                "outcome": outcome(m), "hindrance": m.nv_hindrance_m[0],
                                "rms_jerk": m.ego_rms_jerk,
                                "nv_cost_increase": m.nv_cost_increase[0],
                                "collision": m.collision,
                                "status_counts": r.status_counts()})
            counts = Counter(rec["outcome"] for rec in records)
            want = PAPER[(study, method)]
            rows.append({
                "study": study, "method": method, "paper": want, "runs": len(records),
                "paper_outcome_fraction": counts[want] / len(records),
                "counts": dict(counts),
                "median_hindrance_m": float(np.median([x["hindrance"] for x in records])),
                "median_rms_jerk": float(np.median([x["rms_jerk"] for x in records])),
                "records": records})
            print(f"{study} {method:12s} paper={want:7s} holds in "
                  f"{counts[want]:3d}/{len(records)} runs  {dict(counts)}", flush=True)
    recs = [x for row in rows for x in row["records"]]
    bad = [sum(v for k, v in x["status_counts"].items() if k != "optimal") for x in recs]
    print(f"steps not solved to a proven optimum: {sum(bad)} of "
          f"{sum(sum(x['status_counts'].values()) for x in recs)}, in "
          f"{sum(b > 0 for b in bad)} of {len(recs)} runs; collisions: "
          f"{sum(x['collision'] for x in recs)}", flush=True)
    paired = _paired_nv_cost(rows)
    for p in paired:
        print(f"A: aiMPC's NV cost increase against {p['baseline']}: lower in {p['lower']}, "
              f"equal in {p['equal']}, higher in {p['higher']} of {p['runs']} runs; "
              f"median reduction {p['median_reduction_pct']:.1f} % "
              f"(over the {p['n_reduction']} runs where the baseline's is > 0)", flush=True)
    (out / "sensitivity.json").write_text(json.dumps(rows, indent=1))
    (out / "nv_cost_paired.json").write_text(json.dumps(paired, indent=1))
    _plot(rows, out / "sensitivity.png")
    return 0


def _paired_nv_cost(rows, tol=0.01) -> list[dict]:
    """Study A, the same initial conditions: aiMPC's NV cost increase against each baseline's
    (the paper's "less hindrance" claim, measured by the NV's own cost; see metrics.py).
    Differences within ``tol`` (cost units; typical increases are 1 to 100) count as equal."""
    by = {(r["study"], r["method"]): {(x["offset"], x["dv_ego"], x["dv_nv"]): x
                                      for x in r["records"]} for r in rows}
    ai = by.get(("A", "aimpc"), {})
    out = []
    for base in ("cv", "ca"):
        b = by.get(("A", base), {})
        pairs = [(b[k]["nv_cost_increase"], ai[k]["nv_cost_increase"]) for k in ai if k in b]
        red = [100.0 * (cb - ca) / cb for cb, ca in pairs if cb > tol]
        out.append({"baseline": base, "runs": len(pairs),
                    "lower": sum(ca < cb - tol for cb, ca in pairs),
                    "equal": sum(abs(ca - cb) <= tol for cb, ca in pairs),
                    "higher": sum(ca > cb + tol for cb, ca in pairs),
                    "n_reduction": len(red),
                    "median_reduction_pct": float(np.median(red)) if red else float("nan")})
    return out


def _plot(rows, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = {"unable": 0, "behind": 1, "ahead": 2, "collision": 3}
    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 1.3 * len(rows)), sharex=True)
    for ax, row in zip(axes, rows):
        recs = [r for r in row["records"] if r["dv_ego"] == 0 and r["dv_nv"] == 0]
        x = [r["offset"] for r in recs]
        y = [levels[r["outcome"]] for r in recs]
        ax.plot(x, y, "o", ms=4)  # categories: points, no lines between outcomes
        ax.axhline(levels[row["paper"]], color="tab:green", ls="--", lw=1)
        ax.set_yticks(range(4), list(levels))
        ax.set_ylim(-0.5, 3.5)
        ax.set_ylabel(f"{row['study']} {row['method']}", fontsize=7)
        ax.tick_params(labelsize=6)
    axes[-1].set_xlabel("NV offset (NV start - ego start) [m]; dashed: the paper's outcome")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
