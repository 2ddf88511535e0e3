"""Fault sweep: closed-loop runs under every injected fault kind, with totals.

Every combination of scenario (A, B, C), fault kind (every kind in
``aimpc_drake.params.FAULT_KINDS``), rate (0.2, 0.5, 1.0), seed (1, 2) and method (aimpc, cv)
is run once for the scenario's full duration with the ``bnb`` backend (one fault kind at a time,
``hindrance=False``).  Prints the totals

    runs, completed, collisions, faults_injected, ran_off_ramp

and the list of runs that collided or ran off the ramp.  A run is *completed* when the ego
controller recorded every control step (duration / dt).  This is the sweep behind the counts in
``docs/robustness.md`` ("Counts").

Usage::

    python analysis/fault_sweep.py [--quick] [--out DIR] [--json]

Options:
    --quick    a small subset: scenarios A and C, rate 1.0, seed 1 (every kind, both methods)
    --out DIR  also write DIR/fault_sweep.json (totals, flagged runs, every run)
    --json     print one JSON object (totals and flagged runs) instead of the text report

Full sweep: 3 x 8 x 3 x 2 x 2 = 288 runs, a few minutes.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

from aimpc_drake.cli import c_stdout_to_stderr
from aimpc_drake.faults import faults_injected
from aimpc_drake.params import FAULT_KINDS, FaultParams, FaultSpec, load_scenario
from aimpc_drake.simulate import run_closed_loop

FULL = dict(scenarios=("A", "B", "C"), rates=(0.2, 0.5, 1.0), seeds=(1, 2),
            methods=("aimpc", "cv"))
QUICK = dict(scenarios=("A", "C"), rates=(1.0,), seeds=(1,), methods=("aimpc", "cv"))
TOTAL_KEYS = ("runs", "completed", "collisions", "faults_injected", "ran_off_ramp")


def sweep(scenarios, rates, seeds, methods, kinds=FAULT_KINDS, backend="bnb", progress=None):
    """Run the sweep; return ``(totals, runs)`` with one dict per run."""
    tot = dict.fromkeys(TOTAL_KEYS, 0)
    runs = []
    for name, kind, rate, seed, method in itertools.product(scenarios, kinds, rates, seeds,
                                                            methods):
        base = load_scenario(name)
        sc = base.replace(faults=FaultParams({kind: FaultSpec(rate, seed)}))
        expected = int(round(sc.sim.duration_s / sc.ego_mpc.dt_s))
        t = time.perf_counter()
        r = run_closed_loop(sc, method, backend=backend, hindrance=False)
        rec = dict(scenario=name, kind=kind, rate=rate, seed=seed, method=method,
                   steps=len(r.steps), expected_steps=expected,
                   completed=len(r.steps) == expected,
                   faults_injected=int(sum(faults_injected(r.steps).values())),
                   collision=bool(r.metrics.collision),
                   ran_off_ramp=bool(r.metrics.ran_off_ramp),
                   wall_s=round(time.perf_counter() - t, 3))
        runs.append(rec)
        tot["runs"] += 1
        tot["completed"] += rec["completed"]
        tot["collisions"] += rec["collision"]
        tot["faults_injected"] += rec["faults_injected"]
        tot["ran_off_ramp"] += rec["ran_off_ramp"]
        if progress is not None:
            progress(rec)
    return tot, runs


def _label(r):
    return f"{r['scenario']} {r['method']} {r['kind']} rate {r['rate']} seed {r['seed']}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small subset (see above)")
    p.add_argument("--out", default=None, metavar="DIR", help="write DIR/fault_sweep.json")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    grid = QUICK if a.quick else FULL
    t0 = time.perf_counter()

    def progress(rec):
        flag = " COLLISION" if rec["collision"] else ""
        flag += " RAN-OFF-RAMP" if rec["ran_off_ramp"] else ""
        flag += "" if rec["completed"] else " INCOMPLETE"
        print(f"{_label(rec)}: {rec['steps']}/{rec['expected_steps']} steps, "
              f"{rec['faults_injected']} faults, {rec['wall_s']:.2f} s{flag}",
              file=sys.stderr, flush=True)

    with c_stdout_to_stderr():  # solver C libraries must not pollute --json output
        tot, runs = sweep(**grid, progress=progress)
    flagged = [r for r in runs if r["collision"] or r["ran_off_ramp"] or not r["completed"]]
    report = dict(grid={k: list(v) for k, v in grid.items()}, kinds=list(FAULT_KINDS),
                  backend="bnb", quick=a.quick, totals=tot,
                  flagged=[dict(run=_label(r), collision=r["collision"],
                                ran_off_ramp=r["ran_off_ramp"], completed=r["completed"])
                           for r in flagged],
                  wall_s=round(time.perf_counter() - t0, 1))
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "fault_sweep.json").write_text(json.dumps(dict(report, runs=runs), indent=1))
    if a.json:
        print(json.dumps(report))
    else:
        print(json.dumps(tot))
        print(f"{len(flagged)} run(s) collided, ran off the ramp or did not complete:")
        for r in flagged:
            what = ", ".join(w for w, on in (("collision", r["collision"]),
                                             ("ran off the ramp", r["ran_off_ramp"]),
                                             ("incomplete", not r["completed"])) if on)
            print(f"  {_label(r)}: {what}")
        print(f"wall time {report['wall_s']} s" + (f"; wrote {Path(a.out) / 'fault_sweep.json'}"
                                                  if a.out else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
