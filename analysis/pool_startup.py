"""Start-up of the local pool (``aimpc sweep --workers K``): time to the first row, cold and warm.

    OPENBLAS_NUM_THREADS=1 python analysis/pool_startup.py --workers 2 --pools 3 --out DIR
    OPENBLAS_NUM_THREADS=1 python analysis/pool_startup.py --dask --workers 1 --pools 3 --out DIR

starts ``--pools`` pools of K workers one after the other in this process, each given K trivial
tasks (a task's key columns, ``worker.base_row``, no closed loop), and prints for each: the time
from ``execute`` to the first row and to the pool's end, the CPU time of its workers (each
worker's process CPU time when it answered: with ``spawn`` the interpreter's start and the
imports of pydrake and this package, with ``forkserver`` only what the forked worker did), and
the CPU time the fork server used meanwhile (its imports, once per process, go to the first
pool).  The first pool is "cold", the others "warm".  ``--start-method`` forces one
(``engine.START_METHOD``).  ``--dask``: a Dask ``LocalCluster`` of K workers per "pool"
(``--dask-local K``, the engine's worker settings with that start method), and the time the
cluster took to start.  The printed lines also go to ``OUT/pool_startup.txt``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aimpc_drake.sweep import engine  # noqa: E402
from aimpc_drake.sweep.space import build_scenarios  # noqa: E402
from aimpc_drake.sweep.store import RowStore  # noqa: E402
from aimpc_drake.sweep.study import plan, provenance  # noqa: E402
from aimpc_drake.sweep.worker import base_row  # noqa: E402
from sweep_throughput import processes_cpu_s  # noqa: E402  (analysis/, the script's folder)


def startup_task(task):
    """A task's key columns and this worker process's CPU time so far."""
    row = base_row(task)
    row["proc_cpu_s"] = time.process_time()
    row["status"] = "ok"
    return row


class FirstRow(RowStore):
    def __init__(self, out_dir):
        super().__init__(out_dir)
        self.t_first = None

    def write(self, row):
        if self.t_first is None:
            self.t_first = time.perf_counter()
        super().write(row)


def server_cpu_s() -> float:
    """CPU time of this process's children other than pool workers (the fork server)."""
    return processes_cpu_s(psutil.Process().children())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pools", type=int, default=3)
    ap.add_argument("--start-method", default=None, help="spawn, forkserver (default: the "
                    "engine's)")
    ap.add_argument("--dask", action="store_true", help="a Dask LocalCluster per pool")
    ap.add_argument("--out", default="results/pool_startup", metavar="DIR")
    args = ap.parse_args()
    lines = []
    if args.start_method:
        engine.START_METHOD = args.start_method
    method = engine.START_METHOD or "spawn"
    dask_config = {**engine.DASK_WORKER_CONFIG,
                   "distributed.worker.multiprocessing-method": method}
    scs, _ = build_scenarios(samples=args.workers, seed=3, duration_s=0.8)
    tasks = plan(scs, ["cv"], "bnb", 600.0, provenance())
    for i in range(args.pools):
        with tempfile.TemporaryDirectory() as d:
            st = FirstRow(Path(d))
            s0 = server_cpu_s()
            t0 = time.perf_counter()
            if args.dask:
                stats = engine.execute(tasks, st, dask_local=args.workers, quiet=True,
                                       fn_path="pool_startup:startup_task",
                                       dask_worker_config=dask_config)
            else:
                stats = engine.execute(tasks, st, workers=args.workers, quiet=True,
                                       fn_path="pool_startup:startup_task")
            t1 = time.perf_counter()
            rows = st.read_rows()
            assert len(rows) == len(tasks) and all(r["status"] == "ok" for r in rows), rows
            workers_cpu = sum(r["proc_cpu_s"] for r in rows)
            cluster = (f", cluster start {stats.extra['cluster_start_s']:.3f} s"
                       if args.dask else "")
            lines.append(f"{'cold' if i == 0 else 'warm'}: first row {st.t_first - t0:.3f} s, "
                         f"pool end {t1 - t0:.3f} s{cluster}, workers' CPU {workers_cpu:.2f} s, "
                         f"fork server CPU {server_cpu_s() - s0:.2f} s")
            print(lines[-1], flush=True)
    lines.append(f"start method {method}, {args.workers} {'Dask ' if args.dask else ''}workers")
    print(lines[-1])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "pool_startup.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
