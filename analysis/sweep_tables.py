"""Markdown tables of a sweep's summary, for docs/sweep.md.

    python analysis/sweep_tables.py results/sweep_default [--out DIR]

reads the ``summary.json`` and ``rows.parquet`` that ``aimpc sweep --out SWEEP`` writes, prints
the tables and writes them to ``DIR/tables.md`` (default: the sweep's own folder).  The last
table restricts the rows to the paper's region: ego 8-13 m/s, NV 8-14 m/s (the studies' 10-12
m/s, +-2 m/s) and an NV without a position weight (q_s = 0, as in all three studies).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aimpc_drake.sweep.report import wilson  # noqa: E402
from aimpc_drake.sweep.store import RowStore  # noqa: E402

PAPER_REGION = {"p.initial.ego_v0_m_s": (8.0, 13.0), "p.initial.nv_v0_m_s": (8.0, 14.0),
                "p.nv_mpc.q[0]": (0.0, 0.0)}


def pct(x) -> str:
    if not x or x.get("rate") is None:
        return "n/a"
    return (f"{100 * x['rate']:.1f} [{100 * x['low']:.1f}, {100 * x['high']:.1f}]"
            f" ({x['k']}/{x['n']})")


def mean(x, d=2) -> str:
    if not x or x.get("mean") is None:
        return "n/a"
    if x.get("low") is None:
        return f"{x['mean']:.{d}f}"
    return f"{x['mean']:.{d}f} [{x['low']:.{d}f}, {x['high']:.{d}f}]"


def tables(s: dict) -> str:
    ms = list(s["methods"])
    out = [f"{s['scenarios']} scenarios x {len(ms)} methods; rates in % with 95 % Wilson "
           f"intervals (k/n), means with 95 % bootstrap intervals.", ""]
    head = "| measure | " + " | ".join(ms) + " |"
    out += [head, "|---|" + "---|" * len(ms)]

    def row(label, f):
        out.append(f"| {label} | " + " | ".join(f(s["methods"][m]) for m in ms) + " |")

    row("runs (failed)", lambda e: f"{e['runs']} ({e['failed']})")
    for name, label in (("merged", "merge rate"), ("ahead", "merged ahead"),
                        ("behind", "merged behind"), ("collision", "collision"),
                        ("off_ramp", "off the end of the ramp"), ("stuck", "stuck on the ramp"),
                        ("non_optimal_step", "runs with a step not proven optimal")):
        row(label, lambda e, n=name: pct(e["rates"][n]))
    row("steps not proven optimal", lambda e: f"{e['steps']['not_optimal']}/{e['steps']['total']}")
    for name, label in (("nv_hindrance_m", "NV hindrance [m]"),
                        ("nv_cost_increase", "NV cost increase"),
                        ("ego_rms_jerk", "ego RMS jerk [m/s³]"),
                        ("ego_max_jerk", "ego peak jerk [m/s³]"),
                        ("merge_time_s", "merge time [s]"),
                        ("min_gap_m", "min bumper gap [m]"),
                        ("min_time_headway_s", "min time headway [s]"),
                        ("imputation_error_final", "final weight error (max-abs, 0..1)")):
        row(label, lambda e, n=name: mean(e["means"].get(n)))
    row("min TTC [s], median (p5) over runs closing in",
        lambda e: (f"{e['means']['min_ttc_s']['median']:.1f} ({e['means']['min_ttc_s']['p05']:.1f})"
                   if "min_ttc_s" in e["means"] else "n/a"))
    row("smallest min time headway [s]",
        lambda e: (f"{e['means']['min_time_headway_s']['min']:.2f}"
                   if "min_time_headway_s" in e["means"] else "n/a"))
    row("solve time p50 / p95 / max [ms]",
        lambda e: (f"{e['solve_ms']['p50']:.1f} / {e['solve_ms']['p95']:.1f} / "
                   f"{e['solve_ms']['max']:.0f}" if e["solve_ms"] else "n/a"))
    ref = s["reference"]
    out += ["", f"Paired, {ref} against each method on the same scenarios: wins / ties / losses "
            f"for {ref}, two-sided sign test p.", ""]
    others = list(s["paired"])
    out += ["| measure | " + " | ".join(f"vs {m}" for m in others) + " |",
            "|---|" + "---|" * len(others)]
    names = [n for n in ("merged", "collision", "ego_rms_jerk", "ego_max_jerk",
                         "nv_cost_increase", "min_time_headway_s")
             if any(n in s["paired"][m] for m in others)]
    for n in names:
        cells = []
        for m in others:
            x = s["paired"][m].get(n)
            if not x:
                cells.append("n/a")
                continue
            p = "n/a" if x["sign_test_p"] is None else f"{x['sign_test_p']:.2g}"
            cells.append(f"{x['wins']} / {x['ties']} / {x['losses']}, p = {p}")
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    out += ["", f"Unable to merge, and what {ref} does on those scenarios:", "",
            f"| method | not merged | {ref} merges there |", "|---|---|---|"]
    for m, e in s["failure_region"].items():
        there = e.get(f"{ref}_merges_there")
        out.append(f"| {m} | {e['not_merged']}/{e['runs']} | "
                   f"{pct(there) if there else '-'} |")
    for m, e in s["failure_region"].items():
        for x in e.get("examples", []):
            q = ",".join(f"{w:.12g}" for w in x["nv_q"])
            out.append(f"- {m} {x['outcome']}: `aimpc run --method {m} --backend bnb "
                       f"--ego-speed {x['ego_v0_m_s']} --nv-speed {x['nv_v0_m_s']} "
                       f"--nv-offset {x['nv_offset_m']} --nv-weights {q}` ({x['scenario_id']})")
    return "\n".join(out)


def region_table(rows, methods) -> str:
    sel = [r for r in rows if r.get("status") == "ok" and all(
        lo - 1e-9 <= r[k] <= hi + 1e-9 for k, (lo, hi) in PAPER_REGION.items())]
    out = ["", "The paper's region (ego 8-13 m/s, NV 8-14 m/s, q_s = 0, any offset): "
           f"{len({r['scenario_id'] for r in sel})} scenarios.", "",
           "| method | merge rate | ahead | behind | off the ramp | stuck |",
           "|---|---|---|---|---|---|"]
    for m in methods:
        rs = [r for r in sel if r["method"] == m]
        n = len(rs)

        def cell(pred):
            k = sum(1 for r in rs if pred(r))
            p, lo, hi = wilson(k, n)
            return "n/a" if p is None else f"{100 * p:.1f} [{100 * lo:.1f}, {100 * hi:.1f}] ({k}/{n})"

        out.append(f"| {m} | {cell(lambda r: r.get('merged'))} | "
                   f"{cell(lambda r: r.get('outcome') == 'ahead')} | "
                   f"{cell(lambda r: r.get('outcome') == 'behind')} | "
                   f"{cell(lambda r: r.get('ran_off_ramp'))} | "
                   f"{cell(lambda r: r.get('outcome') == 'stuck')} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=Path, help="the folder aimpc sweep --out wrote")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="write DIR/tables.md (default: the sweep's folder)")
    a = ap.parse_args(argv)
    with open(a.sweep / "summary.json", encoding="utf-8") as f:
        s = json.load(f)
    text = tables(s) + "\n" + region_table(RowStore(a.sweep).read_rows(), list(s["methods"])) + "\n"
    print(text, end="")
    out = a.out or a.sweep
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
