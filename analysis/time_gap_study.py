"""Merge rate against the smallest realised time headway over ``ego_mpc.time_gap_s``.

Runs ``analysis/random_study.py`` once per time gap (same seeded scenarios, its checks, its
resumable ``runs.jsonl`` in ``OUT/T<value>/``) and prints, per method and time gap, over the
scenarios every time gap has finished: merges, runs with an infeasible step, flagged runs
(collision, ramp overrun, lane-band intrusion, v < 0) and the time headway (min, 5th percentile,
median of each run's smallest headway while the body is in the NV's lane).

    python analysis/time_gap_study.py --n 59 --gaps 0,0.3,0.6,1.0 \
        --methods aimpc,cv --out results/time_gap_study
    python analysis/time_gap_study.py --out results/time_gap_study --summary-only
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _runs(out: Path) -> dict[str, list[dict]]:
    res = {}
    for d in sorted(out.glob("T*")):
        f = d / "runs.jsonl"
        if f.exists():
            res[d.name[1:]] = [json.loads(x) for x in f.read_text().splitlines() if x.strip()]
    return res


def table(out: Path, methods: list[str]) -> str:
    runs = _runs(out)
    lines = ["| method | time gap [s] | scenarios | merged | runs with an infeasible step "
             "| flagged runs | time headway min / 5th pct. / median [s] |",
             "|---|---|---|---|---|---|---|"]
    for meth in methods:
        sets = [{r["i"] for r in rs if r["method"] == meth and "error" not in r}
                for rs in runs.values()]
        common = set.intersection(*sets) if sets else set()
        for T in sorted(runs, key=float):
            rs = [r for r in runs[T] if r["method"] == meth and r["i"] in common
                  and "error" not in r]
            if not rs:
                continue
            hw = [r["min_time_headway_s"] for r in rs if r.get("min_time_headway_s") is not None]
            inf = sum(r["solver_statuses"].get("infeasible", 0) > 0 for r in rs)
            bad = sum(bool(r["collision"] or r["ramp_overrun"] or r["lane_band_intrusion"]
                           or r["reversed"]) for r in rs)
            merged = sum(r["merged"] for r in rs)
            q = (f"{min(hw):.2f} / {np.percentile(hw, 5):.2f} / {np.median(hw):.2f}"
                 if hw else "–")
            lines.append(f"| {meth} | {float(T):g} | {len(rs)} | {merged} "
                         f"({100 * merged / len(rs):.1f} %) | {inf} | {bad} | {q} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--gaps", default="0,0.3,0.6,1.0")
    p.add_argument("--methods", default="aimpc,cv")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--summary-only", action="store_true")
    a = p.parse_args(argv)
    methods = [m for m in a.methods.split(",") if m]
    if not a.summary_only:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import random_study
        for T in (float(x) for x in a.gaps.split(",")):
            random_study.main(["--n", str(a.n), "--workers", str(a.workers), "--methods",
                               ",".join(methods), "--time-gap", f"{T:g}",
                               "--out", str(a.out / f"T{T:g}")])
    t = table(a.out, methods)
    (a.out / "table.md").write_text(t)
    print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
