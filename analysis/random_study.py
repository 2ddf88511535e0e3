"""Random closed-loop safety study: seeded, resumable, one command.

Scenario i (i = 0..n-1) is drawn from ``numpy.random.default_rng([seed, i])`` on top of scenario A
(every other parameter at its default): ego and NV initial speeds uniform in [5, 25] m/s, NV
offset uniform in [-25, 25] m, NV weights on the simplex (a vertex with probability 0.2, an edge
point with 0.2, a Dirichlet(1, 1, 1) interior point otherwise), all rounded to 4 decimals so that
the printed ``aimpc run`` command reproduces the run exactly.  Every scenario is run once per
method (aimpc, nonadaptive, cv, ca) with the ``bnb`` backend for the scenario's full 8 s.

Safety is judged from the dense logs only, by :func:`aimpc_drake.metrics.safety_checks`
(rectangle overlap, lane-band intrusion with overlapping bumpers, ramp overrun, v < 0), not
from the controller's flags.

Each finished run is appended as one JSON line to ``OUT/runs.jsonl``; a rerun skips the (i,
method) pairs already there, so the study resumes where it stopped.  ``OUT/summary.json`` and
``OUT/table.md`` (the table of docs/robustness.md) are rewritten at the end.

``--reuse OLD`` takes a run of another study (same seed) as it is if none of its steps used the
safe stop (statuses ``fallback_safe_stop``, ``bad_input``: the only steps that call
``AimpcController._safe_command``) and re-runs the rest.  That is exact for a change confined
to the safe stop that leaves the MIQP's rows alone (e.g. the way-out planes of
``stopping.stop_rows`` bit for bit): until a run's first safe-stop step, both versions
of the code compute the same thing.  ``--verify K`` re-runs K of the reused runs (seeded) and fails unless
every recorded field but the wall time is equal; the result is in ``OUT/verify.json``.

``--band-guard on|off`` sets ``ego_mpc.band_guard`` for every run (docs/safety.md section 6, "The
band guard"); the guard also filters plans' commands, so ``--reuse`` is not exact across it.

Usage::

    nice -n 10 python analysis/random_study.py --n 2000 --out out/random_study [--workers 2]
    python analysis/random_study.py --out out/random_study --summary-only
    python analysis/random_study.py --n 2000 --out out/new --reuse out/old --verify 200
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

METHODS = ("aimpc", "nonadaptive", "cv", "ca")
SPEED_RANGE = (5.0, 25.0)   # [m/s]
OFFSET_RANGE = (-25.0, 25.0)  # [m]
STEP_TIME_LIMIT_S = 30.0  # [s] per MIQP step (see run_one)


def draw(seed: int, i: int) -> dict:
    """Scenario i's initial speeds, offset and NV weights (deterministic in (seed, i))."""
    rng = np.random.default_rng([seed, i])
    ev, nv = (round(float(x), 2) for x in rng.uniform(*SPEED_RANGE, 2))
    off = round(float(rng.uniform(*OFFSET_RANGE)), 2)
    kind = rng.uniform()
    if kind < 0.2:
        q = np.eye(3)[rng.integers(3)]
    elif kind < 0.4:
        q = np.zeros(3)
        j = rng.choice(3, 2, replace=False)
        w = rng.uniform()
        q[j[0]], q[j[1]] = w, 1 - w
    else:
        q = rng.dirichlet(np.ones(3))
    q = np.round(q, 4)
    q[np.argmax(q)] += round(1.0 - float(q.sum()), 4)
    return {"i": i, "ego_speed": ev, "nv_speed": nv, "nv_offset": off,
            "nv_weights": [round(float(x), 4) for x in q]}


def command(sc: dict, method: str) -> str:
    w = ",".join(f"{x:g}" for x in sc["nv_weights"])
    return (f"aimpc run --scenario A --method {method} --backend bnb --ego-speed {sc['ego_speed']}"
            f" --nv-speed {sc['nv_speed']} --nv-offset {sc['nv_offset']} --nv-weights {w} --json")


def run_one(job: tuple[int, dict, str]) -> dict:
    """One closed loop; returns its record (never raises: an exception is recorded)."""
    seed, sc, method = job[:3]
    ego_mpc = job[3] if len(job) > 3 else {}
    sim = job[4] if len(job) > 4 else {}
    from aimpc_drake.safety_measures import safety_checks
    from aimpc_drake.params import load_scenario
    from aimpc_drake.simulate import run_closed_loop

    base = load_scenario("A")
    scen = base.replace(initial={"ego_v0_m_s": sc["ego_speed"], "nv_v0_m_s": sc["nv_speed"],
                                 "nv_offset_m": sc["nv_offset"]},
                        nv_mpc={"q": tuple(sc["nv_weights"])}, ego_mpc=ego_mpc, sim=sim)
    rec = {"seed": seed, **sc, "method": method, **{f"ego_mpc.{k}": v for k, v in ego_mpc.items()},
           **{f"sim.{k}": v for k, v in sim.items()}}
    t0 = time.perf_counter()
    try:
        # A generous per-step limit: the study measures the formulation and the ladder, not
        # the machine's load (on a busy 2-core machine the default 1 s limit can be hit).
        r = run_closed_loop(scen, method, backend="bnb", hindrance=False,
                            time_limit_s=STEP_TIME_LIMIT_S)
    except Exception as exc:  # noqa: BLE001 - a study records, it does not stop
        rec.update(error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)
        return rec
    chk = safety_checks(scen, r.t, r.ego, r.nv[0], r.command[:, 0])
    m = r.metrics
    rec.update(merged=m.merged, merge_position=m.merge_position, merge_time_s=m.merge_time_s,
               statuses=r.status_counts(),
               solver_statuses=dict(Counter(s.solver_status for s in r.steps)),
               wall_s=round(time.perf_counter() - t0, 3), **chk)
    return rec


REUSE_UNLESS = ("fallback_safe_stop", "bad_input")  # statuses of steps that ran the safe stop


def _reusable(rec: dict) -> bool:
    return "error" not in rec and not any(k in rec.get("statuses", {}) for k in REUSE_UNLESS)


def _same(old: dict, new: dict) -> bool:
    skip = {"wall_s", "reused"}
    return ({k: v for k, v in old.items() if k not in skip}
            == {k: v for k, v in new.items() if k not in skip})


def _run_all(jobs, workers: int):
    from aimpc_drake.sweep.engine import map_loops

    yield from map_loops(run_one, jobs, workers, chunksize=4)


def safety_counts(runs) -> dict[str, int]:
    """How many of the study records ``runs`` merged, collided (ego, and NV with NV where
    recorded), ran off the ramp end, intruded into the lane band or reversed: the counts every
    random study reports."""
    runs = list(runs)
    return {"merged": sum(r["merged"] for r in runs),
            "collisions": sum(r["collision"] for r in runs),
            "nv_collisions": sum(r.get("nv_collision", False) for r in runs),
            "ramp_overruns": sum(r["ramp_overrun"] for r in runs),
            "lane_band_intrusions": sum(r["lane_band_intrusion"] for r in runs),
            "reversed": sum(r["reversed"] for r in runs)}


def done_runs(path: Path) -> set[tuple[int, str]]:
    """The (scenario, method) pairs a resumable study's runs.jsonl already holds."""
    out = set()
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by an interrupted run: redone
            out.add((d["i"], d["method"]))
    return out


PLANNED_GAP_M = 3.0  # ego_mpc.gap_m at its default: the study keeps every other parameter


def _below(r: dict) -> bool:
    return r.get("min_gap_m") is not None and r["min_gap_m"] < PLANNED_GAP_M - 1e-6


def summarise(path: Path, n: int | None = None) -> dict:
    """Per-method totals over the runs in ``path`` (scenarios i < n if given)."""
    recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    if n is not None:
        recs = [r for r in recs if r["i"] < n]
    # Only scenarios run by every method count, so methods are compared on the same instances.
    by_i: dict[int, set] = {}
    for r in recs:
        by_i.setdefault(r["i"], set()).add(r["method"])
    common = {i for i, ms in by_i.items() if set(METHODS) <= ms}
    out = {"scenarios": len(common), "methods": {}}
    for meth in METHODS:
        rs = [r for r in recs if r["method"] == meth and r["i"] in common]
        ok = [r for r in rs if "error" not in r]
        hw = [r["min_time_headway_s"] for r in ok if r.get("min_time_headway_s") is not None]
        gaps = [r["min_gap_m"] for r in ok if r.get("min_gap_m") is not None]
        speeds = [r["overrun_speed_m_s"] for r in ok if r.get("ramp_overrun")]
        st = Counter()
        for r in ok:
            st.update(r["statuses"])
        c = safety_counts(ok)
        out["methods"][meth] = {
            "runs": len(rs), "errors": len(rs) - len(ok),
            "merged": c["merged"], "collisions": c["collisions"],
            "ramp_overruns": c["ramp_overruns"],
            "overrun_speed_median_m_s": float(np.median(speeds)) if speeds else None,
            "lane_band_intrusions": c["lane_band_intrusions"], "reversed": c["reversed"],
            "min_speed_m_s": min((r["min_speed_m_s"] for r in ok), default=None),
            "min_gap_m": min(gaps, default=None),
            "min_time_headway_p5_s": float(np.percentile(hw, 5)) if hw else None,
            "min_time_headway_s": min(hw, default=None),
            "runs_with_infeasible_step": sum(
                r["solver_statuses"].get("infeasible", 0) > 0 for r in ok),
            # Does the realised gap fall below the planned one only where a
            # step was infeasible (the NV left the prediction the plan rode on)?
            "runs_gap_below_planned": sum(_below(r) for r in ok),
            "runs_gap_below_planned_with_infeasible_step": sum(
                _below(r) and r["solver_statuses"].get("infeasible", 0) > 0 for r in ok),
            "min_gap_all_steps_optimal_m": min(
                (r["min_gap_m"] for r in ok if r.get("min_gap_m") is not None
                 and r["solver_statuses"].get("infeasible", 0) == 0), default=None),
            "step_statuses": dict(st),
        }
    return out


def table(summary: dict) -> str:
    rows = ["| method | runs | merged | collisions | off the ramp end | lane-band intrusions "
            "| v < 0 | smallest gap [m] | 5th pct. / min time headway [s] "
            "| runs with an infeasible step |",
            "|---|---|---|---|---|---|---|---|---|---|"]

    def f(x, nd=2):
        return "–" if x is None else f"{x:.{nd}f}"

    for meth, s in summary["methods"].items():
        rows.append(f"| {meth} | {s['runs']} | {s['merged']} ({100 * s['merged'] / max(s['runs'], 1):.1f} %) "
                    f"| {s['collisions']} | {s['ramp_overruns']} | {s['lane_band_intrusions']} "
                    f"| {s['reversed']} | {f(s['min_gap_m'])} "
                    f"| {f(s['min_time_headway_p5_s'])} / {f(s['min_time_headway_s'])} "
                    f"| {s['runs_with_infeasible_step']} |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=2000, help="number of scenarios (default 2000)")
    p.add_argument("--seed", type=int, default=20261215)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--summary-only", action="store_true")
    p.add_argument("--time-gap", type=float, default=None,
                   help="ego_mpc.time_gap_s for every run (default: the parameter's default)")
    p.add_argument("--actuator-lag", type=float, default=None,
                   help="sim.ego_actuator_lag_s for every run: a first-order lag [s] in front of "
                        "the ego plant's u_a that the MPC does not model (default 0)")
    p.add_argument("--assumed-lag", type=float, default=None,
                   help="ego_mpc.actuator_lag_s for every run: the actuator lag [s] the "
                        "controller assumes (default 0: the MPC's model)")
    p.add_argument("--ramp-margin", type=float, default=None,
                   help="ego_mpc.ramp_stop_margin_m for every run (default: the parameter's)")
    p.add_argument("--band-guard", choices=("on", "off"), default=None,
                   help="ego_mpc.band_guard for every run (default: the parameter's default)")
    p.add_argument("--reuse", type=Path, default=None,
                   help="another study's OUT: take its runs without a safe-stop step as they "
                        "are (see the module docstring)")
    p.add_argument("--verify", type=int, default=0,
                   help="with --reuse: re-run this many reused runs and require equal records")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runs.jsonl"
    if not args.summary_only:
        methods = [m for m in args.methods.split(",") if m]
        done = done_runs(path)
        ego_mpc = {} if args.time_gap is None else {"time_gap_s": args.time_gap}
        if args.ramp_margin is not None:
            ego_mpc["ramp_stop_margin_m"] = args.ramp_margin
        if args.band_guard is not None:
            ego_mpc["band_guard"] = args.band_guard == "on"
        if args.assumed_lag is not None:
            ego_mpc["actuator_lag_s"] = args.assumed_lag
        sim = {} if args.actuator_lag is None else {"ego_actuator_lag_s": args.actuator_lag}
        reused = []
        if args.reuse is not None:
            if ego_mpc or sim:
                p.error("--reuse takes the old runs' parameters: no --time-gap, --ramp-margin, "
                        "--band-guard, --actuator-lag or --assumed-lag with it")
            old = [json.loads(x) for x in (args.reuse / "runs.jsonl").read_text().splitlines()
                   if x.strip()]
            keep = [r for r in old if r["seed"] == args.seed and r["i"] < args.n
                    and r["method"] in methods and (r["i"], r["method"]) not in done
                    and _reusable(r)]
            with open(path, "a") as fh:
                for r in keep:
                    fh.write(json.dumps({**r, "reused": True}) + "\n")
                    done.add((r["i"], r["method"]))
            reused = keep
            print(f"{len(keep)} runs reused from {args.reuse}", file=sys.stderr)
        jobs = [(args.seed, draw(args.seed, i), m, ego_mpc, sim) for i in range(args.n)
                for m in methods if (i, m) not in done]
        print(f"{len(done)} runs done, {len(jobs)} to go", file=sys.stderr)
        t0 = time.perf_counter()
        with open(path, "a") as fh:
            for k, rec in enumerate(_run_all(jobs, args.workers)):
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                if k % 100 == 0:
                    print(f"{k}/{len(jobs)} {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        if args.verify and reused:
            rng = np.random.default_rng([args.seed, 1])
            pick = [reused[j] for j in rng.choice(len(reused), min(args.verify, len(reused)),
                                                  replace=False)]
            by_key = {(r["i"], r["method"]): r for r in pick}
            vjobs = [(r["seed"], draw(r["seed"], r["i"]), r["method"], ego_mpc, sim) for r in pick]
            diff = [f"{rec['i']} {rec['method']}" for rec in _run_all(vjobs, args.workers)
                    if not _same(by_key[(rec["i"], rec["method"])], rec)]
            (args.out / "verify.json").write_text(json.dumps(
                {"reused": len(reused), "verified": len(pick), "different": diff}, indent=1))
            print(f"verify: {len(pick)} reused runs re-run, {len(diff)} different",
                  file=sys.stderr)
            if diff:
                return 1
    s = summarise(path, args.n)
    s["seed"] = args.seed
    s["load"] = os.getloadavg()
    (args.out / "summary.json").write_text(json.dumps(s, indent=1))
    (args.out / "table.md").write_text(table(s))
    print(table(s))
    bad = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    bad = [r for r in bad if r["i"] < args.n and ("error" in r or r["collision"]
           or r["ramp_overrun"] or r["lane_band_intrusion"] or r["reversed"])]
    (args.out / "flagged.txt").write_text("".join(
        f"{r['method']} i={r['i']}: " + ("error " + r["error"] if "error" in r else ",".join(
            k for k in ("collision", "ramp_overrun", "lane_band_intrusion", "reversed") if r[k]))
        + f"\n  {command(r, r['method'])}\n" for r in bad))
    return 0


if __name__ == "__main__":
    sys.exit(main())
