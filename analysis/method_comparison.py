"""Pair new methods against the stored studies' methods, on the same scenarios.

Runs ``--methods`` (e.g. ``contingency,oracle``) on the scenarios of the stored studies and pairs
each of them with every method the study already holds, scenario by scenario:

* ``random``: the K = 1 random safety study (``analysis/random_study.py``, ``results/random_study``),
  each run made by that script's own ``run_one`` on its own ``draw``;
* ``knv``: the K = 2..4 random study (``analysis/knv_random_study.py``,
  ``results/knv_random_study``), likewise;
* ``drivers``: the unmodelled-driver study (``analysis/unmodelled_drivers.py``,
  ``results/unmodelled_drivers``: studies A/B/C x drivers x NV offsets), likewise;
* ``sweep``: the default sweep (``results/sweep_default``): the new methods' rows come from
  ``aimpc sweep`` with the stored sweep's seed and sample count into ``--sweep-rows DIR``
  (``aimpc sweep --samples 1000 --seed 0 --backend bnb --methods M --out DIR``), paired by the
  sample index; or, with ``--studies sweep``, run here on the stored sweep's own scenarios
  (each row's ``scenario_json``, by :func:`aimpc_drake.sweep.worker.run_task`, the sweep's
  backend and per-step limit) into ``OUT/sweep/runs.jsonl``.

``--n N`` runs the first N scenarios of each study (the studies draw their scenarios
independently, so the first N are a random sample of them); ``--indices`` runs the listed ones
(e.g. the scenarios another method merges in and M did not); a later call adds to the runs.

Each new run is one JSON line in ``OUT/<study>/runs.jsonl`` (a rerun skips the runs there).
``OUT/tables.md`` holds, per study and new method M, against every other method B: the merge
rates with Wilson 95 % intervals, the paired wins / losses (M merges and B does not / the
reverse) with the exact sign test, M's safety counts, the median RMS jerk where the study
records it, and for ``random`` the scenarios where CV merges within the 8 s and aiMPC does not
(how many of those M merges).

    nice -n 10 python analysis/method_comparison.py --methods contingency --studies random,knv,drivers \\
        --out results/contingency_comparison --workers 2
    python analysis/method_comparison.py --methods contingency --out results/contingency_comparison \\
        --sweep-rows results/contingency_sweep --summary-only
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import knv_random_study  # noqa: E402  (the studies' own samplers and run functions)
import random_study  # noqa: E402
import unmodelled_drivers  # noqa: E402

ROOT = HERE.parent
STORED = {"random": ROOT / "results" / "random_study" / "runs.jsonl",
          "knv": ROOT / "results" / "knv_random_study" / "runs.jsonl",
          "drivers": ROOT / "results" / "unmodelled_drivers" / "runs.json",
          "sweep": ROOT / "results" / "sweep_default" / "rows.parquet"}
SEEDS = {"random": 20261215, "knv": 20261224}
SAFETY = ("collision", "nv_collision", "ramp_overrun", "lane_band_intrusion", "reversed")


# -- running ---------------------------------------------------------------------------------

def _driver_key(r: dict) -> tuple:
    return (r["study"], r["driver"], float(r["offset_m"]))


def cv_not_aimpc() -> list[int]:
    """The K = 1 random study's scenarios where CV merges within 8 s and aiMPC does not."""
    by: dict = defaultdict(dict)
    for line in STORED["random"].read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            by[r["i"]][r["method"]] = r.get("merged", False)
    return sorted(i for i, ms in by.items() if ms.get("cv") and not ms.get("aimpc", True))


def _subset(idx: list, n: int | None, indices: list[int] | None) -> list:
    if indices is not None:
        return [i for i in idx if i in set(indices)]
    return idx[:n] if n else idx


def _sweep_scenarios() -> dict[int, str]:
    """{sample index: scenario_json} of the stored default sweep."""
    import pyarrow.parquet as pq
    t = pq.read_table(STORED["sweep"], columns=["index", "scenario_json", "scenario_hash"])
    return {int(i): (js, h) for i, js, h in zip(*(t.column(c).to_pylist() for c in
                                                  ("index", "scenario_json", "scenario_hash")))}


def jobs(study: str, methods: list[str], n: int | None, gap_only: bool = False,
         indices: list[int] | None = None) -> list[tuple]:
    """(study, key, method, args) for every new run of ``study``."""
    if study == "random":
        idx = sorted({json.loads(x)["i"] for x in STORED["random"].read_text().splitlines()
                      if x.strip()})
        idx = _subset(idx, n, indices)
        if gap_only:
            idx = [i for i in cv_not_aimpc() if i in set(idx)]
        return [(study, i, m, (SEEDS["random"], random_study.draw(SEEDS["random"], i), m))
                for i in idx for m in methods]
    if study == "knv":
        idx = sorted({json.loads(x)["i"] for x in STORED["knv"].read_text().splitlines()
                      if x.strip()})
        idx = _subset(idx, n, indices)
        return [(study, i, m, (SEEDS["knv"], i, m)) for i in idx for m in methods]
    if study == "drivers":
        d = json.loads(STORED["drivers"].read_text())
        keys = sorted({_driver_key(r) for r in d["runs"]})
        keys = keys[:n] if n else keys
        return [(study, list(k), m, (k[0], k[1], m, k[2], "bnb",
                                     d["replay_csv"][k[0]] if k[1] == "replay" else None))
                for k in keys for m in methods]
    if study == "sweep":
        sc = _sweep_scenarios()
        idx = _subset(sorted(sc), n, indices)
        return [(study, i, m, {"scenario_id": f"s0-{i}", "method": m, "index": i, "seed": 0,
                               "scenario": json.loads(sc[i][0]), "hash": sc[i][1],
                               "backend": "bnb", "time_limit_s": None})
                for i in idx for m in methods]
    raise SystemExit(f"error: study {study!r} is not run here")


def run_job(job: tuple) -> dict:
    study, key, method, args = job
    if study == "random":
        rec = random_study.run_one(args)
    elif study == "sweep":
        from aimpc_drake.sweep.worker import run_task
        rec = {k: v for k, v in run_task(args).items() if k != "scenario_json"}
        rec["i"] = key
    elif study == "knv":
        rec = knv_random_study.run_one(args)
    else:
        import contextlib
        import io
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                rec = unmodelled_drivers.run_one(*args)
        except ValueError as exc:  # a method the driver refuses (oracle: no true weights)
            rec = {"method": method, "error": str(exc)}
        rec = {**rec, "key": key}
    return rec


def _key(study: str, r: dict):
    return tuple(r["key"]) if study == "drivers" else r["i"]


def _done(path: Path, study: str) -> set:
    out = set()
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            out.add((_key(study, r), r["method"]))
    return out


def run(study: str, methods: list[str], out: Path, workers: int, n: int | None,
        gap_only: bool = False, indices: list[int] | None = None) -> None:
    path = out / study / "runs.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    done = _done(path, study)
    todo = [j for j in jobs(study, methods, n, gap_only, indices)
            if ((tuple(j[1]) if study == "drivers" else j[1]), j[2]) not in done]
    print(f"{study}: {len(done)} runs done, {len(todo)} to go", file=sys.stderr)
    from aimpc_drake.sweep.engine import map_loops
    results = map_loops(run_job, todo, workers)
    t0 = time.perf_counter()
    with open(path, "a") as fh:
        for k, rec in enumerate(results):
            fh.write(json.dumps(rec, default=_plain) + "\n")
            fh.flush()
            if k % 50 == 0:
                print(f"{study}: {k}/{len(todo)} {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr)


def _plain(x):
    """JSON for the numpy scalars and arrays of a sweep row."""
    return x.tolist() if hasattr(x, "tolist") else str(x)


# -- pairing ---------------------------------------------------------------------------------

def _records(study: str, out: Path, sweep_rows: list[Path] | None) -> dict:
    """{key: {method: record}} of the stored study and the new runs, records normalised to
    merged / the safety flags / rms_jerk."""
    by: dict = defaultdict(dict)

    def add(key, method, r):
        if "error" in r and r["error"]:
            return
        by[key][method] = {
            "merged": bool(r["merged"]),
            "merge_time_s": r.get("merge_time_s"),
            **{f: bool(r.get(f, False)) for f in SAFETY},
            "rms_jerk": r.get("ego_rms_jerk"),
            "safe_stop": ("fallback_safe_stop" in r["statuses"]) if "statuses" in r else None,
            "solve_ms": r.get("solve_ms") if isinstance(r.get("solve_ms"), list) else None}

    if study in ("random", "knv"):
        for line in STORED[study].read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                add(r["i"], r["method"], r)
    elif study == "drivers":
        for r in json.loads(STORED["drivers"].read_text())["runs"]:
            add(_driver_key(r), r["method"], {**r, "ramp_overrun": r.get("outcome") == "ran_off_ramp"})
    new = out / study / "runs.jsonl"
    if study != "sweep" and new.exists():
        for line in new.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                if study == "drivers":
                    r = {**r, "ramp_overrun": r.get("outcome") == "ran_off_ramp"}
                add(_key(study, r), r["method"], r)
    if study == "sweep":
        import pyarrow.parquet as pq

        def add_row(r):
            r = {**r, "ramp_overrun": bool(r.get("ran_off_ramp")),
                 "lane_band_intrusion": False, "reversed": False}
            add(int(r["index"]), r["method"], r)

        for src in [STORED["sweep"], *(sweep_rows or [])]:
            p = src if src.suffix == ".parquet" else src / "rows.parquet"
            if not p.exists():
                continue
            for r in pq.read_table(p).to_pylist():
                add_row(r)
        if new.exists():   # rows run here (--studies sweep): they replace the stored ones
            for line in new.read_text().splitlines():
                if line.strip():
                    r = json.loads(line)
                    if r.get("status") == "ok":
                        add_row(r)
    return by


def table(study: str, by: dict, new_methods: list[str]) -> str:
    from aimpc_drake.sweep.report import sign_test, wilson

    lines = []
    methods = sorted({m for ms in by.values() for m in ms})
    for m in new_methods:
        if m not in methods:
            continue
        keys = [k for k, ms in by.items() if m in ms]
        rs = [by[k][m] for k in keys]
        n = len(rs)
        k_merged = sum(r["merged"] for r in rs)
        _, lo, hi = wilson(k_merged, n)
        jerk = [r["rms_jerk"] for r in rs if r["rms_jerk"] is not None]
        counts = ", ".join(f"{f.replace('_', ' ')} {sum(r[f] for r in rs)}" for f in SAFETY)
        stops = [r["safe_stop"] for r in rs if r["safe_stop"] is not None]
        lines += [f"**{study}: {m}** over {n} scenarios: merged {k_merged} "
                  f"({100 * k_merged / n:.1f} %, 95 % CI {100 * lo:.1f}-{100 * hi:.1f}); {counts}"
                  + (f"; runs with a safe stop {sum(stops)}" if stops else "")
                  + (f"; median RMS jerk {np.median(jerk):.2f} m/s^3" if jerk else ""), ""]
        times = [t for r in rs if r["solve_ms"] for t in r["solve_ms"]]
        if times:
            lines += [f"MIQP solve time per step: median {np.median(times):.1f} ms, p99 "
                      f"{np.percentile(times, 99):.1f} ms, max {max(times):.1f} ms "
                      f"({len(times)} steps)", ""]
        lines += [f"| other method | paired scenarios | {m} merged | other merged "
                  f"| {m} wins / losses (sign test p) | other's median RMS jerk |",
                  "|---|---|---|---|---|---|"]
        for b in methods:
            if b == m:
                continue
            ks = [k for k in keys if b in by[k]]
            if not ks:
                continue
            wa = sum(by[k][m]["merged"] for k in ks)
            wb = sum(by[k][b]["merged"] for k in ks)
            w = sum(by[k][m]["merged"] and not by[k][b]["merged"] for k in ks)
            lo_ = sum(by[k][b]["merged"] and not by[k][m]["merged"] for k in ks)
            p = sign_test(w, lo_)
            jb = [by[k][b]["rms_jerk"] for k in ks if by[k][b]["rms_jerk"] is not None]
            lines.append(f"| {b} | {len(ks)} | {wa} ({100 * wa / len(ks):.1f} %) "
                         f"| {wb} ({100 * wb / len(ks):.1f} %) "
                         f"| {w} / {lo_} (p = {'–' if p is None else f'{p:.3g}'}) "
                         f"| {f'{np.median(jb):.2f}' if jb else '–'} |")
        lines.append("")
        if study == "random" and {"cv", "aimpc"} <= set(methods):
            gap = [k for k in keys if {"cv", "aimpc"} <= set(by[k])
                   and by[k]["cv"]["merged"] and not by[k]["aimpc"]["merged"]]
            lines += [f"Scenarios where CV merges within 8 s and aiMPC does not: {len(gap)}; "
                      f"{m} merges in {sum(by[k][m]['merged'] for k in gap)} of them.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--methods", required=True, help="comma-separated new methods")
    p.add_argument("--studies", default="random,knv,drivers",
                   help="studies to run the new methods on (random, knv, drivers)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--n", type=int, default=None, help="the first N scenarios of each study")
    p.add_argument("--indices", default=None,
                   help="only these scenarios (comma-separated indices, or @FILE of them); "
                        "random, knv, sweep")
    p.add_argument("--gap-only", action="store_true",
                   help="random: only the scenarios where CV merges within 8 s and aiMPC does not")
    p.add_argument("--sweep-rows", type=Path, nargs="+", default=None, metavar="DIR",
                   help="`aimpc sweep` outputs with the new methods' rows (paired by index)")
    p.add_argument("--summary-only", action="store_true")
    p.add_argument("--tables", type=Path, default=None, metavar="FILE",
                   help="where the tables go (default OUT/tables.md); with --n, --indices or "
                        "--gap-only they pair only the selected scenarios")
    a = p.parse_args(argv)
    from aimpc_drake.methods import parse_method
    methods = [m for m in a.methods.split(",") if m]
    for m in methods:
        try:
            parse_method(m)
        except ValueError as exc:
            p.error(str(exc))
    studies = [s for s in a.studies.split(",") if s]
    bad = [s for s in studies if s not in ("random", "knv", "drivers", "sweep")]
    if bad:
        p.error(f"unknown studies {bad}: choose from random, knv, drivers, sweep")
    indices = None
    if a.indices is not None:
        text = Path(a.indices[1:]).read_text() if a.indices.startswith("@") else a.indices
        try:
            indices = [int(x) for x in text.replace(",", " ").split()]
        except ValueError:
            p.error(f"--indices {a.indices!r}: need integers (comma-separated or in @FILE)")
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.summary_only:
        for s in studies:
            run(s, methods, a.out, a.workers, a.n, a.gap_only, indices)
    selecting = a.n is not None or indices is not None or a.gap_only
    parts = []
    for s in studies + (["sweep"] if a.sweep_rows and "sweep" not in studies else []):
        by = _records(s, a.out, a.sweep_rows)
        if selecting and s in studies:
            keep = {(tuple(j[1]) if s == "drivers" else j[1])
                    for j in jobs(s, methods[:1], a.n, a.gap_only, indices)}
            by = {k: v for k, v in by.items() if k in keep}
        parts.append(table(s, by, methods))
    text = "\n".join(parts)
    (a.tables or a.out / "tables.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
