"""Throughput of ``aimpc sweep``'s executors on the same closed loops.

    python analysis/sweep_throughput.py --samples 30 --out results/sweep_throughput

runs the same tasks (random scenarios, seed 11, the given methods, bnb) on: the calling process
(``inline``, no pool), the local pool with 1 and 2 workers, and a Dask ``LocalCluster`` with 1
and 2 workers (``dask1``/``dask2``: the engine's worker settings,
``engine.DASK_WORKER_CONFIG``; ``dask1-default``/``dask2-default``: Dask's default settings,
for comparison).  ``--rounds R`` runs every configuration R times, interleaved (round 1: all
configurations, round 2: all again, ...), so that a change of the machine's load hits each
alike; the derived figures use the per-configuration median over the rounds.  For each it records the wall time with start-up, the time to the first row, the
steady throughput (closed loops per minute between the first and the last completed row), the
mean time of a run inside its worker (``wall_s`` of the rows), and the per-run overhead of the
engine: the steady time per row times the workers, minus the mean run time, over the mean run
time.  The machine's load average is recorded before and after each configuration; on a shared
machine the figures are only comparable within one invocation.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aimpc_drake.sweep.engine import DASK_WORKER_CONFIG, execute  # noqa: E402
from aimpc_drake.sweep.space import build_scenarios  # noqa: E402
from aimpc_drake.sweep.store import RowStore  # noqa: E402
from aimpc_drake.sweep.study import plan, provenance  # noqa: E402


def processes_cpu_s(processes, seen: dict | None = None) -> float:
    """CPU seconds (user + system) used so far by these live processes (ones that have
    exited meanwhile count 0).  With ``seen`` ({(pid, start time): CPU seconds}, updated): by
    every process read into it so far, each at its last reading, exited ones included."""
    total = 0.0
    for p in processes:
        try:
            with p.oneshot():
                t = p.cpu_times()
                key = (p.pid, p.create_time())
            total += t.user + t.system
            if seen is not None:
                seen[key] = t.user + t.system
        except psutil.Error:
            pass
    return total if seen is None else sum(seen.values())


def tree_cpu_s(seen: dict | None = None) -> float:
    """CPU seconds used so far by this process and its live descendants (the pool's workers;
    a LocalCluster's scheduler runs here, its nannies and workers are descendants); with
    ``seen``, also by the descendants that have exited since they were read into it."""
    me = psutil.Process()
    return processes_cpu_s([me, *me.children(recursive=True)], seen)


class TimedStore(RowStore):
    """A RowStore that notes when each row arrived, and the CPU time of the process tree then:
    every process of the tree seen so far, at its last reading (a pool replaces its workers,
    ``engine.WORKER_MAX_RSS_MB``; a replaced worker keeps the CPU it was last seen with)."""

    def __init__(self, out_dir):
        super().__init__(out_dir)
        self.times: list[float] = []
        self.cpu: list[float] = []
        self._seen: dict[tuple[int, float], float] = {}

    def write(self, row):
        self.times.append(time.perf_counter())
        self.cpu.append(tree_cpu_s(self._seen))
        return super().write(row)


def _cpu_s() -> float:
    """CPU seconds of this process and of every descendant that has ended (pool workers, Dask
    nannies and their workers are waited for when the executor closes)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def measure(name: str, tasks, **kw) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix=f"thr-{name}-"))
    store = TimedStore(tmp)
    load0 = os.getloadavg()
    cpu0 = _cpu_s()
    t0 = time.perf_counter()
    stats = execute(tasks, store, quiet=True, **kw)
    wall = time.perf_counter() - t0
    cpu_all = _cpu_s() - cpu0   # every process of the engine, once they have all ended
    rows = store.read_rows()
    load1 = os.getloadavg()
    shutil.rmtree(tmp, ignore_errors=True)
    ts = store.times
    n = len(ts)
    steady = (ts[-1] - ts[0]) / (n - 1) if n > 1 else float("nan")  # s per row, steady
    run_s = [r["wall_s"] for r in rows if r.get("status") == "ok"]
    mean_run = sum(run_s) / len(run_s)
    workers = max(1, stats.workers)
    cpu_run = [r["cpu_s"] for r in rows if r.get("status") == "ok"]
    mean_cpu_run = sum(cpu_run) / len(cpu_run)
    cpu_steady = (store.cpu[-1] - store.cpu[0]) / (n - 1) if n > 1 else float("nan")
    return {
        "executor": name, "workers": stats.workers, "rows": n, "failed": stats.failed,
        "cpu_s_total_with_startup": cpu_all,
        "cpu_s_per_row_steady": cpu_steady,
        "cpu_s_per_run_in_worker": mean_cpu_run,
        "cpu_overhead_per_run": (cpu_steady - mean_cpu_run) / mean_cpu_run,
        "wall_s": wall, "first_row_s": ts[0] - t0 if ts else None,
        "runs_per_min_wall": 60 * n / wall,
        "runs_per_min_steady": 60 / steady,
        "mean_run_s_in_worker": mean_run,
        "overhead_per_run": (steady * workers - mean_run) / mean_run,
        "load_before": load0, "load_after": load1,
        **{k: v for k, v in stats.extra.items()},
    }


def idle_cluster_cpu(worker_config, seconds: float, workers: int = 1) -> float:
    """CPU of an idle LocalCluster (scheduler, nannies, workers; no tasks), in cores."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    with dask.config.set(dict(worker_config)):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        time.sleep(2.0)   # past the start-up
        c0, t0 = tree_cpu_s(), time.perf_counter()
        time.sleep(seconds)
        return (tree_cpu_s() - c0) / (time.perf_counter() - t0)
    finally:
        client.close()
        cluster.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=30)
    ap.add_argument("--methods", default="aimpc,cv")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--configs", default="inline,local1,local2,dask1,dask2")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--idle", type=float, default=0.0, metavar="S",
                    help="also measure an idle 1-worker LocalCluster's CPU for S seconds, with "
                         "the engine's and with Dask's default settings")
    ap.add_argument("--file", default="throughput.json", help="output file name in --out")
    ap.add_argument("--out", default="results/sweep_throughput")
    args = ap.parse_args(argv)
    scs, _ = build_scenarios(samples=args.samples, seed=args.seed)
    tasks = plan(scs, args.methods.split(","), "bnb", None, provenance())
    configs = {"inline": {"workers": 0}, "local1": {"workers": 1}, "local2": {"workers": 2},
               "dask1": {"dask_local": 1}, "dask2": {"dask_local": 2},
               "dask1-default": {"dask_local": 1, "dask_worker_config": {}},
               "dask2-default": {"dask_local": 2, "dask_worker_config": {}}}
    results = []
    for rnd in range(args.rounds):
        for name in args.configs.split(","):
            res = measure(name, tasks, **configs[name])
            res["round"] = rnd
            results.append(res)
            print(json.dumps(res), flush=True)
    by = {}
    for name in args.configs.split(","):
        rs = [r for r in results if r["executor"] == name]
        by[name] = {k: float(np.median([r[k] for r in rs]))
                    for k in ("runs_per_min_steady", "mean_run_s_in_worker", "overhead_per_run",
                              "wall_s", "first_row_s", "cpu_s_per_row_steady",
                              "cpu_s_per_run_in_worker", "cpu_overhead_per_run")}
    derived = {"median_over_rounds": by}
    if args.idle > 0:
        derived["idle_cluster_cores"] = {
            "engine": idle_cluster_cpu(DASK_WORKER_CONFIG, args.idle),
            "dask_default": idle_cluster_cpu({}, args.idle)}
        print(json.dumps(derived["idle_cluster_cores"]), flush=True)
    if "local1" in by and "local2" in by:
        derived["speedup_local_2_vs_1"] = (by["local2"]["runs_per_min_steady"]
                                           / by["local1"]["runs_per_min_steady"])
    if "dask1" in by and "dask2" in by:
        derived["speedup_dask_2_vs_1"] = (by["dask2"]["runs_per_min_steady"]
                                          / by["dask1"]["runs_per_min_steady"])
    for k in ("1", "2"):
        for d in (f"dask{k}", f"dask{k}-default"):
            if f"local{k}" in by and d in by:
                tag = "" if d == f"dask{k}" else "_dask_default_config"
                derived[f"dask_vs_local_time_per_run_{k}{tag}"] = (
                    by[f"local{k}"]["runs_per_min_steady"] / by[d]["runs_per_min_steady"] - 1)
    for k in ("1", "2"):
        for d in (f"dask{k}", f"dask{k}-default"):
            if f"local{k}" in by and d in by:
                tag = "" if d == f"dask{k}" else "_dask_default_config"
                derived[f"dask_vs_local_cpu_per_row_{k}{tag}"] = (
                    by[d]["cpu_s_per_row_steady"] / by[f"local{k}"]["cpu_s_per_row_steady"] - 1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"command": " ".join(["python", "analysis/sweep_throughput.py", *sys.argv[1:]]),
           "load_note": "wall-clock figures compare only within one invocation; CPU figures "
                        "(process-tree CPU per row between the first and last row) are less "
                        "sensitive to the machine's load",
           "tasks": len(tasks), "cpu_count": os.cpu_count(), "results": results,
           "derived": derived, **provenance()}
    doc["uptime_after"] = os.getloadavg()
    (out / args.file).write_text(json.dumps(doc, indent=1))
    print(json.dumps(derived))
    return 0


if __name__ == "__main__":
    sys.exit(main())
