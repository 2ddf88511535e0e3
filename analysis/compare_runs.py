"""Two computations of one study, run by run: which runs changed their outcome, and how far the
measured values moved in the others.  For a change that should not change behaviour (e.g. the
exact plants against the integrated ones).

    python analysis/compare_runs.py OLD NEW [--out DIR]

OLD and NEW are sweep row files (``rows.parquet`` of ``aimpc sweep --out DIR``; the run's key
is ``(scenario_id, method)``) or random-study run files (``runs.jsonl`` of
``analysis/random_study.py``; key ``(i, method)``).  Prints, per outcome field, how many runs
differ (and the first few keys), then per measured value the largest and 99th-percentile
absolute change over the runs whose step statuses are equal.  Exit status 1 if a run is missing
or an outcome differs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

OUTCOMES = ("merged", "merge_position", "merge_time_s", "collision", "ran_off_ramp", "outcome",
            "lane_band_intrusion", "ramp_overrun", "reversed", "status")
STATUSES = ("step_status_counts", "statuses", "solver_statuses")
VALUES = ("min_gap_m", "min_time_headway_s", "min_speed_m_s", "nv_hindrance_m",
          "nv_cost_increase", "ego_rms_jerk", "imputation_error_final")


def load(path: Path) -> dict:
    """A study's runs: a sweep's ``rows.parquet`` (or its folder) or a ``runs.jsonl``."""
    if path.is_dir():
        found = [path / n for n in ("rows.parquet", "runs.jsonl") if (path / n).is_file()]
        if not found:
            raise SystemExit(f"compare_runs: {path} has no rows.parquet or runs.jsonl")
        path = found[0]
    if not path.is_file():
        raise SystemExit(f"compare_runs: {path} is not a file")
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return {(r["scenario_id"], r["method"]): r for r in pq.read_table(path).to_pylist()}
    runs = (json.loads(line) for line in path.read_text().splitlines() if line.strip())
    return {(r["i"], r["method"]): r for r in runs}


def compare(old: dict, new: dict) -> tuple[list[str], bool]:
    lines, ok = [], True
    missing = sorted(set(old) ^ set(new), key=str)
    lines.append(f"{len(old)} runs against {len(new)}; in one only: {len(missing)}")
    ok &= not missing
    common = [k for k in old if k in new]
    if not common:
        return lines + ["no run in both"], False
    for field in OUTCOMES + STATUSES:
        if field not in old[common[0]]:
            continue
        diff = [k for k in common if old[k].get(field) != new[k].get(field)]
        lines.append(f"{field}: {len(diff)} differ {diff[:6] if diff else ''}".rstrip())
        ok &= field in STATUSES or not diff
    same = [k for k in common
            if all(old[k].get(f) == new[k].get(f) for f in STATUSES)]
    for field in VALUES:
        d = sorted(abs(old[k][field] - new[k][field]) for k in same
                   if old[k].get(field) is not None and new[k].get(field) is not None)
        if d:
            lines.append(f"{field}: max change {d[-1]:.3g}, p99 {d[int(0.99 * (len(d) - 1))]:.3g}"
                         f" over {len(d)} runs")
    return lines, ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="also write the report to DIR/compare_runs.txt")
    a = ap.parse_args(argv)
    lines, ok = compare(load(a.old), load(a.new))
    print("\n".join(lines))
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "compare_runs.txt").write_text("\n".join(lines) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
