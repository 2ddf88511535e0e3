"""The ego is not its own model: a first-order actuator lag in front of the ego's plant.

Runs ``analysis/random_study.py`` (its seeded K = 1 scenarios, the first ``--n``, its dense-log
safety checks and resumable ``runs.jsonl``) once per actuator lag ``sim.ego_actuator_lag_s``
(the MPC does not model it), ramp-stop margin ``ego_mpc.ramp_stop_margin_m`` and the lag the
controller assumes ``ego_mpc.actuator_lag_s`` (``--assumed``, 0: the MPC's model), in
``OUT/lag<tau>_margin<m>/`` (``OUT/lag<tau>_margin<m>_assumed<lam>/`` with lam > 0), and prints per method, lag and margin, over the scenarios every
combination has finished: merges, collisions, ramp overruns, lane-band intrusions, v < 0 and
the runs that needed the safe stop.

    python analysis/actuator_lag_study.py --n 100 --lags 0,0.2,0.4 --margins 1 \\
        --methods aimpc --out results/actuator_lag_study
    python analysis/actuator_lag_study.py --out results/actuator_lag_study --summary-only
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from random_study import safety_counts  # noqa: E402  (the counts every random study reports)

SAFE_STOP = ("fallback_safe_stop", "bad_input")  # step statuses that ran the safe stop


def _runs(out: Path) -> dict[tuple[float, float, float], list[dict]]:
    res = {}
    for d in sorted(out.glob("lag*_margin*")):
        f = d / "runs.jsonl"
        if f.exists():
            lag, rest = d.name[3:].split("_margin")
            margin, _, assumed = rest.partition("_assumed")
            res[(float(lag), float(margin), float(assumed or 0))] = [
                json.loads(x) for x in f.read_text().splitlines() if x.strip()]
    return res


def _dir(lag: float, margin: float, assumed: float) -> str:
    return f"lag{lag:g}_margin{margin:g}" + (f"_assumed{assumed:g}" if assumed > 0 else "")


def table(out: Path, methods: list[str], lags=None, margins=None, assumed=None) -> str:
    """The table over the runs in ``out`` (only these lags / margins / assumed lags if
    given)."""
    runs = {k: v for k, v in _runs(out).items()
            if (lags is None or k[0] in lags) and (margins is None or k[1] in margins)
            and (assumed is None or k[2] in assumed)}
    lines = ["| method | actuator lag [s] | assumed lag [s] | ramp-stop margin [m] | scenarios "
             "| merged "
             "| collisions | off the ramp end | lane-band intrusions | v < 0 "
             "| runs with a safe stop |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for meth in methods:
        sets = [{r["i"] for r in rs if r["method"] == meth and "error" not in r}
                for rs in runs.values()]
        common = set.intersection(*sets) if sets else set()
        for key in sorted(runs):
            rs = [r for r in runs[key] if r["method"] == meth and r["i"] in common
                  and "error" not in r]
            if not rs:
                continue
            c = safety_counts(rs)
            merged = c["merged"]
            stops = sum(any(s in r["statuses"] for s in SAFE_STOP) for r in rs)
            lines.append(
                f"| {meth} | {key[0]:g} | {key[2]:g} | {key[1]:g} | {len(rs)} | {merged} "
                f"({100 * merged / len(rs):.1f} %) | {c['collisions']} | {c['ramp_overruns']} "
                f"| {c['lane_band_intrusions']} | {c['reversed']} | {stops} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=500, help="the random study's first N scenarios")
    p.add_argument("--lags", default=None,
                   help="actuator lags [s], comma-separated (default 0,0.2,0.4; with "
                        "--summary-only: the table's rows, default all)")
    p.add_argument("--margins", default=None,
                   help="ramp-stop margins [m], comma-separated (default 1; with "
                        "--summary-only: the table's rows, default all)")
    p.add_argument("--assumed", default=None,
                   help="ego_mpc.actuator_lag_s, the lag the controller assumes [s], "
                        "comma-separated (default 0; with --summary-only: the table's rows)")
    p.add_argument("--methods", default="aimpc")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--quick", action="store_true", help="10 scenarios")
    p.add_argument("--summary-only", action="store_true")
    a = p.parse_args(argv)
    methods = [m for m in a.methods.split(",") if m]
    n = 10 if a.quick else a.n
    lags = None if a.lags is None else [float(x) for x in a.lags.split(",")]
    margins = None if a.margins is None else [float(x) for x in a.margins.split(",")]
    assumed = None if a.assumed is None else [float(x) for x in a.assumed.split(",")]
    if not a.summary_only:
        import random_study
        for margin in margins or [1.0]:
            for lam in assumed or [0.0]:
                for lag in lags or [0.0, 0.2, 0.4]:
                    random_study.main(["--n", str(n), "--workers", str(a.workers), "--methods",
                                       ",".join(methods), "--actuator-lag", f"{lag:g}",
                                       "--ramp-margin", f"{margin:g}",
                                       "--assumed-lag", f"{lam:g}",
                                       "--out", str(a.out / _dir(lag, margin, lam))])
    a.out.mkdir(parents=True, exist_ok=True)
    t = table(a.out, methods, lags if a.summary_only else None,
              margins if a.summary_only else None, assumed if a.summary_only else None)
    (a.out / "table.md").write_text(t)
    print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
