"""Per-step solve times of the contingency method in closed loops of the K > 1 random study.

Runs ``contingency`` (backend bnb, the study's per-step limit) on scenarios of the K > 1 random
study (``analysis/knv_random_study.py``'s own ``draw``), or with ``--scenarios`` on built-in
scenarios (20 steps each), and records, per MIQP step, the solve's
wall time and the process CPU time it used (``time.process_time`` around the controller's call
of the solver seam, as ``analysis/slow_steps.py`` wraps it), its status and cost.  On a machine
shared with other jobs the wall times include their use of the cores; CPU time far less so.

``OUT/steps.jsonl``: one line per closed loop.  ``OUT/table.md``: median / p95 / max of both
times per K and the statuses.  ``--compare A B`` prints the table of two such directories side
by side with the ratios A / B (e.g. two checkouts run one scenario after the other, so that the
load is shared):

    nice -n 10 python analysis/contingency_step_times.py --out results/contingency_times --n 30
    nice -n 10 python analysis/contingency_step_times.py --out /tmp/b --scenarios A,B,C,hil,gap,two_lanes
    python analysis/contingency_step_times.py --out /tmp/t --indices 3,12 --quick
    python analysis/contingency_step_times.py --compare /tmp/main /tmp/branch --out /tmp/cmp
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import aimpc_drake  # noqa: F401  (first: one BLAS thread, as the package sets it, before numpy)
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from knv_random_study import STEP_TIME_LIMIT_S, draw  # noqa: E402
from method_comparison import SEEDS  # noqa: E402

SEED = SEEDS["knv"]


def run(i, duration_s: float | None = None) -> dict:
    """Closed loop i of the K > 1 study (or the built-in scenario named i) with contingency:
    per-step wall and CPU times."""
    from aimpc_drake.params import load_scenario, scenario_from_dict
    from aimpc_drake.simulate import run_closed_loop
    from aimpc_drake.systems import ego_controller as ec

    if isinstance(i, str):
        sc = load_scenario(i)
        if duration_s is not None:
            sc = sc.replace(sim={"duration_s": duration_s})
    else:
        data = draw(SEED, i)
        if duration_s is not None:
            data.setdefault("sim", {})["duration_s"] = duration_s
        sc = scenario_from_dict(data)
    real = ec.faulty_solve
    cpu = []

    def timed(*a, **kw):
        c0 = time.process_time()
        try:
            return real(*a, **kw)
        finally:
            cpu.append(1e3 * (time.process_time() - c0))

    ec.faulty_solve = timed
    try:
        r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False,
                            time_limit_s=STEP_TIME_LIMIT_S)
    finally:
        ec.faulty_solve = real
    steps = [s for s in r.steps if s.backend != "none"]
    return {"i": i, "k": sc.n_nv, "solve_ms": [round(1e3 * s.solve_time_s, 3) for s in steps],
            "solve_cpu_ms": [round(c, 3) for c in cpu],
            "status": [s.status for s in steps], "solver_status": [s.solver_status for s in steps],
            "cost": [s.cost for s in steps], "merged": bool(r.metrics.merged)}


def _stats(a) -> str:
    a = np.asarray(a, float)
    return f"{np.median(a):.1f} / {np.percentile(a, 95):.1f} / {a.max():.1f}"


def _by_k(path: Path) -> dict:
    out: dict = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            out.setdefault(r["k"], []).append(r)
    return out


def table(path: Path) -> str:
    """Per K (per scenario for built-in ones): steps, wall and CPU statistics, statuses."""
    lines = ["| K | loops | steps | wall median / p95 / max [ms] | CPU median / p95 / max [ms] "
             "| solver statuses |", "|---|---|---|---|---|---|"]
    groups = sorted(_by_k(path).items())
    named = [(f"{r['i']} ({r['k']})", [r]) for _, rs in groups for r in rs
             if isinstance(r["i"], str)]
    if named:
        lines[0] = lines[0].replace("| K | loops", "| scenario (K) | loops")
        groups = named
    for k, rs in groups:
        wall = [t for r in rs for t in r["solve_ms"]]
        cpu = [t for r in rs for t in r["solve_cpu_ms"]]
        st: dict = {}
        for r in rs:
            for s in r["solver_status"]:
                st[s] = st.get(s, 0) + 1
        lines.append(f"| {k} | {len(rs)} | {len(wall)} | {_stats(wall)} | {_stats(cpu)} | "
                     + ", ".join(f"{v} {s}" for s, v in sorted(st.items())) + " |")
    return "\n".join(lines) + "\n"


def compare(a: Path, b: Path) -> str:
    """The two directories' per-K statistics on the loops both hold, and the ratios a / b."""
    A, B = _by_k(a / "steps.jsonl"), _by_k(b / "steps.jsonl")
    if any(isinstance(r["i"], str) for rs in A.values() for r in rs):   # per scenario
        A = {f"{r['i']} ({r['k']})": [r] for rs in A.values() for r in rs}
        B = {f"{r['i']} ({r['k']})": [r] for rs in B.values() for r in rs}
    lines = [f"| K or scenario | loops | {a.name} wall median / p95 / max [ms] | {b.name} wall | ratio "
             f"(median, p95, max) | {a.name} CPU [ms] | {b.name} CPU | CPU ratio | same "
             "status and cost |", "|---|---|---|---|---|---|---|---|---|"]
    for k in sorted(set(A) & set(B)):
        ra, rb = {r["i"]: r for r in A[k]}, {r["i"]: r for r in B[k]}
        both = sorted(set(ra) & set(rb))
        row = [str(k), str(len(both))]
        for key in ("solve_ms", "solve_cpu_ms"):
            xa = np.array([t for i in both for t in ra[i][key]])
            xb = np.array([t for i in both for t in rb[i][key]])
            q = [(np.median(x), np.percentile(x, 95), x.max()) for x in (xa, xb)]
            row += [_stats(xa), _stats(xb),
                    ", ".join(f"{u / v:.2f}" for u, v in zip(q[0], q[1]))]
        same = n = 0
        for i in both:
            for sa, sb, ca, cb in zip(ra[i]["solver_status"], rb[i]["solver_status"],
                                      ra[i]["cost"], rb[i]["cost"]):
                n += 1
                same += sa == sb and (ca == cb or abs(ca - cb) <= 1e-6 * max(1.0, abs(cb)))
        row.append(f"{same} of {n}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--n", type=int, default=30, help="the first N scenarios with K <= --k-max")
    p.add_argument("--k-max", type=int, default=3)
    p.add_argument("--indices", default=None, help="comma-separated study indices instead")
    p.add_argument("--scenarios", default=None,
                   help="comma-separated built-in scenario names instead (e.g. A,B,gap)")
    p.add_argument("--quick", action="store_true", help="2 s closed loops")
    p.add_argument("--compare", type=Path, nargs=2, default=None, metavar="DIR")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.compare:
        t = compare(*a.compare)
        (a.out / "compare.md").write_text(t)
        print(t)
        return 0
    if a.scenarios:
        from aimpc_drake.params import builtin_scenarios
        idx = [x.strip() for x in a.scenarios.split(",") if x.strip()]
        bad = [x for x in idx if x not in builtin_scenarios()]
        if bad:
            p.error(f"--scenarios: unknown {bad}; built-in: {builtin_scenarios()}")
    elif a.indices:
        try:
            idx = [int(x) for x in a.indices.split(",") if x.strip()]
        except ValueError:
            p.error(f"--indices {a.indices!r}: need comma-separated integers")
    else:
        if a.n < 1:
            p.error("--n must be >= 1")
        idx, i = [], 0
        while len(idx) < a.n:
            if 2 <= len(draw(SEED, i)["nvs"]) <= a.k_max:
                idx.append(i)
            i += 1
    path = a.out / "steps.jsonl"
    done = {json.loads(x)["i"] for x in path.read_text().splitlines() if x.strip()} \
        if path.is_file() else set()
    from aimpc_drake.sweep.engine import map_loops

    todo = [i for i in idx if i not in done]
    with open(path, "a") as fh:   # one process, its heap settled after each loop
        for rec in map_loops(lambda i: run(i, 2.0 if a.quick else None), todo, workers=1):
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
    t = table(path)
    (a.out / "table.md").write_text(t)
    print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
