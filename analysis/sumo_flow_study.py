"""Merging into SUMO traffic: merge rate, time to merge, collisions and gaps per flow and method.

Each run is ``aimpc sumo --scenario A --flow F --seed S --method M --backend bnb`` for
``--duration`` seconds (default 20 s): both main lanes carry SUMO's Krauss traffic of F cars per
hour and lane (Poisson arrivals drawn by SUMO's seed S), the ego observes the K = 2 nearest
target-lane cars (its leader and follower, re-chosen every SUMO step;
:mod:`aimpc_drake.systems.sumo_traffic`).  Flows 400, 800, 1200 and 1800 veh/h per lane, seeds
0 .. n-1, methods aimpc, cv and ca.

Per (flow, method) the table gives the merge rate with its 95 % Wilson interval
(:func:`aimpc_drake.sweep.report.wilson`), the time to merge of the merged runs (median, 90th
percentile), SUMO's collision reports (runs with a collision involving the ego; every collision
of the network), our own checks against the observed cars (collision, lane-band intrusion;
:func:`aimpc_drake.cosim.observed_checks`), ramp overruns, runs that used the safe stop, and the
smallest gaps: SUMO's SSM device on the ego (min TTC over its conflicts, min time gap TGAP to
its leader) and our min time headway to the observed cars while the ego's body is in the target
lane (either car following).

Each run is one JSON line in ``OUT/runs.jsonl``; a rerun skips the (flow, seed, method) triples
already there, and the jobs run seed by seed across every flow and method, so a study stopped
early has (nearly) equal counts everywhere.  ``OUT/table.md`` holds the table.

    nice -n 10 python analysis/sumo_flow_study.py --n 60 --out results/sumo_flow_study
    python analysis/sumo_flow_study.py --out results/sumo_flow_study --summary-only
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

FLOWS = (400, 800, 1200, 1800)
METHODS = ("aimpc", "cv", "ca")
DURATION_S = 20.0


def run_one(job: tuple[int, int, str, float]) -> dict:
    """One merge into traffic; its record (an exception is recorded, never raised)."""
    flow, seed, method, duration = job
    from aimpc_drake.cosim import run_sumo_traffic
    from aimpc_drake.params import load_scenario
    from aimpc_drake.safety_measures import min_speed_exact

    rec = {"flow": flow, "seed": seed, "method": method, "duration_s": duration}
    t0 = time.perf_counter()
    try:
        sc = load_scenario("A").replace(sumo={"seed": seed})
        r = run_sumo_traffic(sc, method, flow, backend="bnb", duration_s=duration)
    except Exception as exc:  # noqa: BLE001 - a study records, it does not stop
        rec.update(error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)
        return rec
    m, s = r.metrics, r.sumo
    times = [1e3 * st.solve_time_s for st in r.steps if st.backend != "none"]
    vmin = min_speed_exact(r.t, r.ego[:, 1], r.ego[:, 2], r.command[:, 0],
                           r.scenario.vehicle.tau_s)
    rec.update(merged=m.merged, merge_time_s=m.merge_time_s, ramp_overrun=m.ran_off_ramp,
               reversed=bool(vmin < -1e-6), sumo_ego_collisions=s["ego_collisions"],
               sumo_collisions=s["collisions"], cars_inserted=s["cars_inserted"],
               slot_changes=s["slot_changes"], ssm=s["ssm"], observed=s["observed"],
               statuses=r.status_counts(),
               solve_ms_max=round(max(times), 3) if times else None,
               wall_s=round(time.perf_counter() - t0, 3))
    return rec


def _fmt(v, digits=2):
    return "–" if v is None else f"{v:.{digits}f}"


def table(path: Path) -> str:
    from aimpc_drake.sweep.report import wilson

    recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    ok = [r for r in recs if "error" not in r]
    seeds = {f: sorted({r["seed"] for r in ok if r["flow"] == f}) for f in FLOWS}
    durations = "/".join(f"{d:g}" for d in sorted({r["duration_s"] for r in ok}))
    lines = [f"{len(ok)} runs of {durations} s (errors: {len(recs) - len(ok)}); seeds per "
             "flow: " + ", ".join(f"{f}: {len(seeds[f])}" for f in FLOWS), "",
             "| flow [veh/h/lane] | method | runs | merged (95 % Wilson) | time to merge "
             "median / p90 [s] | SUMO: runs with an ego collision | SUMO: all collisions "
             "| ours: collisions / lane-band intrusions | ramp overruns | runs with a safe stop "
             "| SSM min TTC [s] | SSM min time gap [s] | our min headway [s] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for f in FLOWS:
        for meth in METHODS:
            rs = [r for r in ok if r["flow"] == f and r["method"] == meth]
            if not rs:
                continue
            n = len(rs)
            k = sum(r["merged"] for r in rs)
            p, lo, hi = wilson(k, n)
            mt = [r["merge_time_s"] for r in rs if r["merged"]]
            mt_s = (f"{np.median(mt):.2f} / {np.percentile(mt, 90):.2f}" if mt else "–")

            def least(vals):
                vals = [v for v in vals if v is not None]
                return min(vals) if vals else None
            lines.append(
                f"| {f} | {meth} | {n} | {k} ({100 * p:.1f} %, {100 * lo:.1f}-{100 * hi:.1f}) "
                f"| {mt_s} | {sum(r['sumo_ego_collisions'] > 0 for r in rs)} "
                f"| {sum(r['sumo_collisions'] for r in rs)} "
                f"| {sum(r['observed']['collision'] for r in rs)} / "
                f"{sum(r['observed']['lane_band_intrusion'] for r in rs)} "
                f"| {sum(r['ramp_overrun'] for r in rs)} "
                f"| {sum('fallback_safe_stop' in r['statuses'] for r in rs)} "
                f"| {_fmt(least(r['ssm']['min_ttc_s'] for r in rs))} "
                f"| {_fmt(least(r['ssm']['min_time_gap_s'] for r in rs))} "
                f"| {_fmt(least(r['observed']['min_time_headway_s'] for r in rs))} |")
    merges = {f: sum(r["merged"] for r in ok if r["flow"] == f) for f in FLOWS}
    ego_coll = {f: sum(r["sumo_ego_collisions"] for r in ok if r["flow"] == f) for f in FLOWS}
    lines += ["", "Merges per flow (all methods) and SUMO-reported collisions with the ego: "
              + "; ".join(f"{f}: {merges[f]} merges, {ego_coll[f]} ego collisions"
                          for f in FLOWS)]
    walls = [r["wall_s"] for r in ok]
    if walls:
        lines.append(f"Wall time per run: median {np.median(walls):.1f} s, max "
                     f"{max(walls):.1f} s.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=70, help="seeds 0 .. n-1 per flow (default 70)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--duration", type=float, default=DURATION_S,
                   help=f"seconds per run (default {DURATION_S:g})")
    p.add_argument("--quick", action="store_true", help="1 seed, 8 s runs")
    p.add_argument("--summary-only", action="store_true")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / "runs.jsonl"
    n, duration = (1, 8.0) if a.quick else (a.n, a.duration)
    if not a.summary_only:
        done = set()
        if path.exists():
            for line in path.read_text().splitlines():
                try:
                    d = json.loads(line)
                except json.JSONDecodeError:
                    continue   # a line cut by an interrupted run: redone
                done.add((d["flow"], d["seed"], d["method"]))
        jobs = [(f, s, m, duration) for s in range(n) for f in FLOWS for m in METHODS
                if (f, s, m) not in done]
        print(f"{len(done)} runs done, {len(jobs)} to go", file=sys.stderr)
        t0 = time.perf_counter()
        with open(path, "a") as fh:
            for j, job in enumerate(jobs):
                fh.write(json.dumps(run_one(job)) + "\n")
                fh.flush()
                if j % 12 == 0:
                    print(f"{j}/{len(jobs)} {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if not path.exists():
        p.error(f"{path}: no runs yet")
    t = table(path)
    (a.out / "table.md").write_text(t)
    print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
