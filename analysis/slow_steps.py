"""The slowest closed-loop MIQP steps of the K > 1 random study, re-solved alone.

Reads a study's ``runs.jsonl`` (``analysis/knv_random_study.py``; default
``results/knv_random_study``), takes the ``--top`` slowest steps (run i, method, index of the
solved step in the run's ``solve_ms``), re-runs each of those closed loops (the scenario drawn
by ``knv_random_study.draw``, backend ``bnb``, the study's per-step time limit) and, at each
chosen step, solves the controller's program as it is at that step ``--repeat`` times with the
structured branch-and-bound it uses (``aimpc_drake.solvers.merge_bnb``), counting the node QPs,
the DAQP infeasibility verdicts and how they were proved (a Farkas certificate from DAQP, the
one-row box test or HiGHS's LP, ``aimpc_drake.solvers.daqp_qp``) and the OSQP fall-backs.  The
loop's own solve at that step is kept, so the run goes on as in the study.

``OUT/slow_steps.md`` holds the table, slowest re-solve first (time in the study, fastest
re-solve [ms] in wall and in process CPU time, status, node QPs, side branchings, infeasible
nodes by proof, HiGHS LPs, OSQP fall-backs; ``--show`` rows); ``OUT/slow_steps.jsonl`` one
record per step.  Wall times include whatever else the machine runs (CPU time far less so):
compare them in one run, as ratios.

    python analysis/slow_steps.py --out results/slow_steps
    python analysis/slow_steps.py --out results/slow_steps300 --top 300 --repeat 1 --show 15
    python analysis/slow_steps.py --out /tmp/slow --quick     # the 5 slowest, 1 repeat
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from knv_random_study import STEP_TIME_LIMIT_S, draw  # noqa: E402  (the study's scenarios)

STUDY = Path(__file__).resolve().parent.parent / "results" / "knv_random_study"


def slowest_steps(path: Path, top: int) -> list[dict]:
    """The ``top`` slowest solved steps of a study's runs: (i, method, k, step, solve_ms)."""
    out = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        r = json.loads(line)
        for j, t in enumerate(r.get("solve_ms", ())):
            out.append({"seed": r["seed"], "i": r["i"], "method": r["method"], "k": r["k"],
                        "step": j, "study_ms": t, "n_study": len(r["solve_ms"])})
    out.sort(key=lambda s: -s["study_ms"])
    return out[:top]


class _Counts:
    """Counters of the node-QP engine's work, patched onto DaqpQP for one solve."""

    KEYS = ("qp", "infeasible", "farkas", "row", "lp", "osqp")

    def __init__(self):
        self.c = dict.fromkeys(self.KEYS, 0)

    @contextmanager
    def patched(self):
        from aimpc_drake.solvers import daqp_qp

        cls = daqp_qp.DaqpQP
        orig = {n: getattr(cls, n) for n in ("solve", "_row_infeasible", "_lp_infeasible",
                                             "_fallback", "dual_bound")}
        c = self.c

        def solve(qp, *a, **kw):
            c["qp"] += 1
            out = orig["solve"](qp, *a, **kw)
            c["infeasible"] += out[0] == "infeasible"
            return out

        def row(qp, *a):
            v = orig["_row_infeasible"](qp, *a)
            c["row"] += bool(v)
            return v

        def lp(qp, *a):
            c["lp"] += 1
            return orig["_lp_infeasible"](qp, *a)

        def fallback(qp, *a):
            c["osqp"] += 1
            return orig["_fallback"](qp, *a)

        def dual_bound(qp, *a, **kw):
            v = orig["dual_bound"](qp, *a, **kw)
            if kw.get("cert") and v > 0:
                c["farkas"] += 1
            return v

        for n, f in (("solve", solve), ("_row_infeasible", row), ("_lp_infeasible", lp),
                     ("_fallback", fallback), ("dual_bound", dual_bound)):
            setattr(cls, n, f)
        try:
            yield self
        finally:
            for n, f in orig.items():
                setattr(cls, n, f)


def replay(seed: int, i: int, method: str, steps: set[int], at_step) -> dict:
    """Run closed loop (i, method) of the study; at each main MIQP solve whose index is in
    ``steps`` call ``at_step(j, solve, prog, kwargs)`` (its return value is kept under j) and
    continue the loop with the controller's own solve.  Returns ({j: at_step's value}, the
    number of main solves of the run)."""
    from aimpc_drake.params import scenario_from_dict
    from aimpc_drake.simulate import run_closed_loop
    from aimpc_drake.systems import ego_controller as ec

    real_faulty, real_solve = ec.faulty_solve, ec.solve
    seen, out = [0], {}

    def faulty(solve, injector, k, prog, **kw):
        j = seen[0]
        seen[0] += 1
        if j in steps:
            out[j] = at_step(j, real_solve, prog, kw)
        res = real_faulty(solve, injector, k, prog, **kw)
        if j in out and res[0] is not None:
            out[j]["loop_ms"] = 1e3 * res[0].solve_time_s
            c0, c1 = res[0].get_optimal_cost(), out[j]["cost"]
            out[j]["same"] = bool(res[0].status == out[j]["status"] and (
                c0 == c1 or abs(c0 - c1) <= 1e-9 * max(1.0, abs(c1))))
        return res

    ec.faulty_solve = faulty
    try:
        run_closed_loop(scenario_from_dict(draw(seed, i)), method, backend="bnb",
                        hindrance=False, time_limit_s=STEP_TIME_LIMIT_S)
    finally:
        ec.faulty_solve, ec.solve = real_faulty, real_solve
    return out, seen[0]


def time_step(repeat: int):
    """An ``at_step`` for :func:`replay`: the step's solve ``repeat`` times, its counts."""

    def at_step(j, solve, prog, kw):
        times, cpu, res, cnt = [], [], None, None
        for _ in range(repeat):
            c = _Counts()
            with c.patched():
                c0, t0 = time.process_time(), time.perf_counter()
                res = solve(prog, **kw)
                times.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
            cnt = c.c
        det = res.detail or ""
        nb = _field(det, "side branchings")
        return {"ms": min(times), "cpu_ms": min(cpu), "ms_all": [round(t, 2) for t in times],
                "status": res.status,
                "cost": float(res.get_optimal_cost()), "nodes": int(res.nodes),
                "branchings": nb, **cnt, "detail": det}

    return at_step


def _field(detail: str, name: str) -> int:
    """The integer before ``name`` in a structured-search detail string (-1 if absent)."""
    for part in detail.replace(";", ",").split(","):
        part = part.strip()
        if name in part:
            try:
                return int(part.split()[0])
            except ValueError:
                return -1
    return -1


def measure(picks: list[dict], repeat: int) -> list[dict]:
    """:func:`time_step` at each pick (one closed loop per run), slowest in the study first."""
    by_run: dict = {}
    for p in picks:
        by_run.setdefault((p["seed"], p["i"], p["method"]), []).append(p)
    recs = []
    for (seed, i, method), ps in by_run.items():
        got, n = replay(seed, i, method, {p["step"] for p in ps}, time_step(repeat))
        for p in ps:
            recs.append({**p, "n_solves": n, "n_study": p["n_study"],
                         **got.get(p["step"], {"status": "not reached"})})
    recs.sort(key=lambda r: -r["study_ms"])
    return recs


def table(recs: list[dict], show: int | None = None) -> str:
    """The markdown table of :func:`measure`'s records, slowest re-solve first (``show``
    rows), and a summary line over all of them."""
    rows = sorted(recs, key=lambda r: -r.get("ms", np.inf))[:show]
    lines = ["| run i | method | K | step | study [ms] | alone [ms] | CPU [ms] | status | node QPs "
             "| side branchings | infeasible nodes (DAQP certificate / one-row / HiGHS) | HiGHS LPs "
             "| OSQP |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "ms" not in r:
            lines.append(f"| {r['i']} | {r['method']} | {r['k']} | {r['step']} "
                         f"| {r['study_ms']:.1f} | – | – | {r['status']} | | | | | |")
            continue
        lines.append(f"| {r['i']} | {r['method']} | {r['k']} | {r['step']} "
                     f"| {r['study_ms']:.1f} | {r['ms']:.1f} | {r['cpu_ms']:.1f} | {r['status']} "
                     f"| {r['nodes']} "
                     f"| {r['branchings']} | {r['infeasible']} ({r['farkas']} / {r['row']} / "
                     f"{r['infeasible'] - r['farkas'] - r['row']}) | {r['lp']} | {r['osqp']} |")
    ms = [r["ms"] for r in recs if "ms" in r]
    if ms:
        same = sum(bool(r.get("same")) for r in recs)
        lines += ["", f"{len(ms)} steps re-solved alone: median {np.median(ms):.1f} ms, "
                  f"max {max(ms):.1f} ms, {sum(t <= 10.0 for t in ms)} in 10 ms or less "
                  f"(study: median {np.median([r['study_ms'] for r in recs]):.1f} ms, max "
                  f"{max(r['study_ms'] for r in recs):.1f} ms); the loop's own solve gave the "
                  f"same status and cost at {same} of them."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--study", type=Path, default=STUDY,
                   help="directory with the study's runs.jsonl (default %(default)s)")
    p.add_argument("--top", type=int, default=30, help="number of slowest steps (default 30)")
    p.add_argument("--repeat", type=int, default=3, help="solves per step (default 3)")
    p.add_argument("--show", type=int, default=None, help="table rows (default: every step)")
    p.add_argument("--quick", action="store_true", help="the 5 slowest steps, 1 solve each")
    a = p.parse_args(argv)
    path = a.study / "runs.jsonl"
    if not path.is_file():
        p.error(f"{path}: no such file")
    if a.top < 1 or a.repeat < 1:
        p.error("--top and --repeat must be >= 1")
    top, repeat = (5, 1) if a.quick else (a.top, a.repeat)
    recs = measure(slowest_steps(path, top), repeat)
    a.out.mkdir(parents=True, exist_ok=True)
    with open(a.out / "slow_steps.jsonl", "w") as fh:
        for r in recs:
            fh.write(json.dumps(r) + "\n")
    t = table(recs, a.show)
    (a.out / "slow_steps.md").write_text(t)
    print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
