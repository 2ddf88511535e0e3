"""The built-in K-NV scenarios (``gap``, ``platoon``, ``two_lanes``) with every method: the
table of docs/k-nvs.md and one figure per scenario.

Each scenario x method is one closed loop (``aimpc_drake.simulate.run_closed_loop``, the same
code as ``aimpc run``), with the per-step wall-clock limit given by ``--time-limit`` (default
600 s: effectively none, so the outcome does not depend on the machine's load).  Writes into
``--out``: ``knv_{scenario}_{method}.png`` (top view with all NVs and time histories; the aiMPC
one is docs/k-nvs.md's figure) and ``knv_scenarios.json`` (per run: merged, the gap taken, merge
time, collisions with any NV and between NVs, min gap, per-NV hindrance and cost increase, RMS
jerk, step statuses, solve times median/p95/max).  Resumable: runs already in the JSON are kept.

Usage::

    python analysis/knv_scenarios.py --backend bnb --out docs/figures
    python analysis/knv_scenarios.py --scenarios gap --methods aimpc --quick --out /tmp/k
    python analysis/knv_scenarios.py --table --out docs/figures    # the table of docs/k-nvs.md
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from aimpc_drake.cli import jsonable  # noqa: E402
from aimpc_drake.params import load_scenario  # noqa: E402
from aimpc_drake.simulate import run_closed_loop  # noqa: E402
from aimpc_drake.viz.plotting import plot_run  # noqa: E402

SCENARIOS = ("gap", "platoon", "two_lanes")
METHODS = ("aimpc", "nonadaptive", "oracle", "cv", "ca")
KEYS = ("n_nv", "backend", "merged", "merge_position", "merge_gap", "merge_slot", "merge_time_s",
        "ran_off_ramp", "collision", "nv_collision", "min_gap_m", "ego_rms_jerk",
        "solver_status_counts", "solve_time_ms")
# Per-NV keys of the JSON's ``nvs`` entries, kept as lists (NV 1 first).
NV_KEYS = {"nv_hindrance_m": "hindrance_m", "nv_cost_increase": "cost_increase",
           "weight_error": "weight_error"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/figures", metavar="DIR")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--backend", default="bnb")
    ap.add_argument("--time-limit", type=float, default=600.0, metavar="S")
    ap.add_argument("--quick", action="store_true", help="4 s runs, no figures")
    ap.add_argument("--table", action="store_true",
                    help="print the table of docs/k-nvs.md from --out's knv_scenarios.json; run nothing")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "knv_scenarios.json"
    table = json.loads(path.read_text()) if path.is_file() and not args.quick else {}
    if args.table:
        print(markdown_table(table))
        return 0
    for name in args.scenarios.split(","):
        sc = load_scenario(name)
        if args.quick:
            sc = sc.replace(sim={"duration_s": 4.0})
        for method in args.methods.split(","):
            key = f"{name}/{method}"
            if key in table and table[key].get("backend_requested") == args.backend:
                continue
            start = time.perf_counter()
            run = run_closed_loop(sc, method, backend=args.backend,
                                  time_limit_s=args.time_limit)
            j = run.to_json()
            row = {k: j.get(k) for k in KEYS}
            row.update({k: [nv[key] for nv in j["nvs"]] for k, key in NV_KEYS.items()})
            for k in NV_KEYS:   # one null for "not computed" (as in the stored table)
                if all(v is None for v in row[k]):
                    row[k] = None
            row.update(backend_requested=args.backend, time_limit_s=args.time_limit,
                       wall_s=round(time.perf_counter() - start, 1))
            table[key] = jsonable(row)
            if not args.quick:
                plot_run(run, out, stem=f"knv_{name}_{method}")
                path.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
            print(key, {k: row[k] for k in ("merged", "merge_gap", "collision",
                                             "nv_collision", "min_gap_m")}, flush=True)
    if args.quick:
        print(json.dumps(table, indent=1, sort_keys=True))
    return 0


def _fmt(v, nd=2) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x, nd) for x in v) + "]"
    if isinstance(v, float):
        text = f"{v:.{nd}f}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text  # no "-0.0"
    return str(v)


def markdown_table(table: dict) -> str:
    """One row per scenario x method: the outcome, safety, per-NV hindrance, jerk, steps."""
    rows = ["| scenario | method | outcome | collision (ego-NV / NV-NV) | min gap [m] | "
            "NV hindrance [m] | NV cost increase | ego RMS jerk [m/s³] | steps | "
            "solve ms median / max |", "|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(table, key=lambda k: (SCENARIOS.index(k.split("/")[0]),
                                            METHODS.index(k.split("/")[1]))):
        r = table[key]
        name, method = key.split("/")
        outcome = (f"merged {r['merge_gap']} at {r['merge_time_s']:.2f} s" if r["merged"]
                   else "unable to merge")
        steps = ", ".join(f"{n} {k}" for k, n in sorted(r["solver_status_counts"].items()))
        st = r["solve_time_ms"]
        rows.append(f"| {name} | {method} | {outcome} | "
                    f"{'YES' if r['collision'] else 'no'} / "
                    f"{'YES' if r['nv_collision'] else 'no'} | {_fmt(r['min_gap_m'])} | "
                    f"{_fmt(r['nv_hindrance_m'], 1)} | {_fmt(r['nv_cost_increase'], 1)} | "
                    f"{_fmt(r['ego_rms_jerk'])} | {steps} | "
                    f"{_fmt(st['median'], 1)} / {_fmt(st['max'], 1)} |")
    return "\n".join(rows)


if __name__ == "__main__":
    raise SystemExit(main())
