"""Collector pauses in a study worker, with and without settling the heap after each loop.

Runs the same closed loops of the K > 1 random study (``analysis/knv_random_study.py``'s
``run_one``) in two fresh processes, one that calls
:func:`aimpc_drake.sweep.engine.settle_heap` after each loop and one that does not, and reports
for each: every full (generation-2) collection's pause during the loops after the first
(not the settling's own), the slowest MIQP
steps and the wall time.  docs/performance.md quotes it.

    python analysis/gc_pauses.py --out results/gc_pauses            # 60 loops per process
    python analysis/gc_pauses.py --out results/gc_pauses --quick    # 6 loops
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(settle: bool, first: int, n: int, method: str) -> dict:
    """One process's measurement (runs in the child)."""
    import gc

    sys.path.insert(0, str(HERE))
    from knv_random_study import run_one

    from aimpc_drake.sweep.engine import settle_heap

    pauses: list[float] = []
    start: dict[str, float] = {}
    loop = {"k": 0}

    def cb(phase, info):
        if phase == "start":
            start["t"] = time.perf_counter()
        elif info["generation"] == 2 and loop["k"] > 0 and not loop.get("settling"):
            pauses.append(round(1e3 * (time.perf_counter() - start["t"]), 1))

    gc.callbacks.append(cb)
    worst, t0 = [], time.perf_counter()
    for i in range(first, first + n):
        rec = run_one((20261224, i, method))
        worst.append(max(rec.get("solve_ms") or [0.0]))
        if settle:
            loop["settling"] = True
            settle_heap()
            loop["settling"] = False
        loop["k"] += 1
    return {"settle": settle, "loops": n, "wall_s": round(time.perf_counter() - t0, 2),
            "full_collection_pauses_ms": pauses,
            "slowest_steps_ms": sorted(worst)[-5:]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--quick", action="store_true", help="6 loops per process")
    p.add_argument("--first", type=int, default=200, help="first scenario index (200)")
    p.add_argument("--method", default="cv")
    p.add_argument("--child", choices=("0", "1"), help=argparse.SUPPRESS)
    p.add_argument("--n", type=int, default=60, help="loops per process (60)")
    a = p.parse_args(argv)
    n = 6 if a.quick else a.n
    if a.child is not None:
        print(json.dumps(child(a.child == "1", a.first, n, a.method)))
        return 0
    rows = []
    for settle in ("0", "1"):
        cmd = [sys.executable, __file__, "--out", str(a.out), "--child", settle,
               "--first", str(a.first), "--n", str(n), "--method", a.method]
        rows.append(json.loads(subprocess.run(cmd, check=True, capture_output=True,
                                              text=True).stdout.splitlines()[-1]))
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "gc_pauses.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = ["| settle_heap after each loop | loops | full-collection pauses after loop 1 [ms] "
             "| slowest 5 steps [ms] | wall [s] |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {'yes' if r['settle'] else 'no'} | {r['loops']} | "
                     f"{', '.join(map(str, r['full_collection_pauses_ms'])) or 'none'} | "
                     f"{', '.join(f'{x:.1f}' for x in r['slowest_steps_ms'])} | {r['wall_s']} |")
    (a.out / "gc_pauses.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
