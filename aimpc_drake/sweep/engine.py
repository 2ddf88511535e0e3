"""Executors: run tasks, store each row as it completes.

* ``inline``: in the calling process (``--workers 0``; debugging, tests).
* ``local`` (the default): a pool of K worker processes, each given one task at a time over a
  pipe, so the parent always knows which task a worker holds.  The workers are forked from a
  ``forkserver`` that has imported pydrake and this package once per calling process (where
  the platform has one: Linux, macOS; else ``spawn``), see :func:`pool_context`.  A worker that
  dies (segfault, ``os._exit``, out of memory, killed) or exceeds ``run_timeout_s`` turns its
  task into a failed row with the reason, is replaced, and the sweep goes on.
* ``dask``: Dask distributed, against a scheduler address (``--scheduler tcp://HOST:8786``, or
  ``tls://HOST:8786`` with the client's certificates: :func:`dask_security`) or a
  ``LocalCluster`` started here (``--dask-local K``, one thread per worker process).  The workers
  need this package installed; they build their Drake objects themselves (only plain task
  mappings and rows travel).  A task whose workers keep dying ends as ``KilledWorker``, which
  becomes a failed row.

Rows are written by the calling process only (:class:`~aimpc_drake.sweep.store.RowStore`).
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Any, Callable, Iterable, Mapping

from .store import RowStore
from .worker import failed_row

DEFAULT_TASK_FN = "aimpc_drake.sweep.worker:run_task"
# When a pool process is replaced.  Drake's Python LeafSystems are never freed (a known
# limitation of pydrake: their bound methods sit in reference cycles the collector cannot break),
# so every diagram a process builds stays in it, about 7 MB at K = 2-4; a process holding
# thousands of them holds gigabytes, and without :func:`settle_heap` every full garbage
# collection would pause it for seconds, inside an MIQP step.  A study's pool
# (:func:`map_loops`) builds a diagram per closed loop and replaces a worker after
# LOOPS_PER_WORKER loops: about 1.4 GB at most per worker.  The sweep's local pool
# (:func:`run_local`) re-runs cached diagrams (:class:`~aimpc_drake.sweep.runner.LoopRunner`),
# whose loops leave only their frozen survivors (a small fraction of a diagram); it replaces a
# worker once the worker's peak resident memory, which it reports with each row, passes
# WORKER_MAX_RSS_MB, the same bound measured rather than counted.  A replacement costs a fork
# and the new worker's first builds; the memory bound spends it only where the memory is.
LOOPS_PER_WORKER = 200
WORKER_MAX_RSS_MB = 1500.0   # MB of peak resident memory; about LOOPS_PER_WORKER K = 2-4 builds


def peak_rss_mb() -> float | None:
    """This process's peak resident memory [MB] (``getrusage``; None where there is none)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1e6 if sys.platform == "darwin" else 1e3)   # bytes on macOS, KB elsewhere


def settle_heap() -> None:
    """Collect the garbage a finished closed loop left, then freeze what survives.

    Called by a pool worker after each closed loop.  What survives a loop in a worker is module
    state and the loop's immortal diagram (above); ``gc.freeze()`` moves it into the collector's
    permanent generation, which no later collection walks.  Without it every full collection
    walks the whole heap, 35-85 ms on a worker's first loops and growing with every diagram,
    and it runs inside whichever MIQP step allocated last, as a slow step.  With it a full
    collection walks only the objects of the running loop; the call itself costs under a
    millisecond after the first loop.  Only for processes that run loops and nothing else:
    frozen objects are never freed."""
    import gc

    gc.collect()
    gc.freeze()


def map_loops(fn: Callable[[Any], Any], jobs: Iterable[Any], workers: int,
              chunksize: int = 2) -> Iterable[Any]:
    """``fn(job)`` for every job: the closed-loop map of the analysis studies.

    ``workers > 1``: a forked pool, results in completion order, each worker replaced after
    :data:`LOOPS_PER_WORKER` loops; otherwise in this process, in order.  Either way the heap
    is settled (:func:`settle_heap`) after each loop, so a study's step times hold no collector
    pauses over the diagrams of earlier loops."""
    import functools

    task = functools.partial(settled, fn)
    if workers > 1:
        with mp.get_context("fork").Pool(workers, maxtasksperchild=LOOPS_PER_WORKER) as pool:
            yield from pool.imap_unordered(task, jobs, chunksize=chunksize)
    else:
        yield from map(task, jobs)


def settled(fn: Callable[[Any], Any], job: Any) -> Any:
    """``fn(job)``, then :func:`settle_heap`: the task a study's pool maps over its jobs
    (``pool.imap_unordered(functools.partial(settled, run_one), jobs)``)."""
    try:
        return fn(job)
    finally:
        settle_heap()
# How local pool workers (and a --dask-local cluster's workers) start.  ``spawn`` starts a fresh
# interpreter per worker that imports pydrake and this package again (about 1 s of CPU time, at
# every pool start and every replacement of a dead worker); a ``forkserver`` imports them once,
# in a single-threaded server process started by the first pool, and forks each worker from it
# in milliseconds (docs/sweep.md "Pool start-up").  None: ``spawn``.
START_METHOD = "forkserver" if "forkserver" in mp.get_all_start_methods() else None
# What the fork server imports before it forks (the worker's imports; ``distributed`` too when
# the calling process uses it).  Not ``__main__``: a script's own imports may start threads; each
# worker imports the main module itself, as under ``spawn``.
FORKSERVER_PRELOAD = ("aimpc_drake.sweep.engine", "aimpc_drake.sweep.worker")
# Dask settings of a LocalCluster started here (``--dask-local``).  A closed loop is a long
# pure-Python task.  The worker's statistical profiler samples every thread's stack every 10 ms
# under the GIL, and the event loops' periodic checks (20 ms ticks, 100 ms memory monitor, 500 ms
# system monitor) run all the time: with Dask's defaults a row cost 20.2 % (1 worker) and 12.9 %
# (2 workers) more CPU than in the local pool, with these 7.9 % and 6.3 %, and an idle 1-worker
# cluster used 0.070 of a core against 0.016 (docs/sweep.md "Throughput",
# results/sweep_throughput/dask_overhead.json).  None of them is needed by a sweep: no dashboard
# is started, and a worker over its memory limit is still stopped within 1 s.  A remote cluster
# (``--scheduler``) keeps its own configuration: set these in its workers' dask config.
DASK_WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.tick.interval": "200ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    # Forked from the pool's fork server (pydrake imported there), not spawned: a LocalCluster
    # after the first in a process starts in about 0.1 s, not 1.2 s (docs/sweep.md).
    "distributed.worker.multiprocessing-method": START_METHOD or "spawn",
}


def resolve(fn_path: str) -> Callable:
    mod, _, name = fn_path.partition(":")
    return getattr(importlib.import_module(mod), name)


def quiet_stdout() -> None:
    """In a worker process: send file descriptor 1 (C libraries' notes) to stderr, so that a
    ``--json`` sweep's stdout carries only the report."""
    try:
        sys.stdout.flush()
        os.dup2(2, 1)
    except OSError:
        pass


@dataclass
class Progress:
    total: int
    quiet: bool = False
    done: int = 0
    failed: int = 0
    _bar: Any = None

    def __post_init__(self) -> None:
        if not self.quiet and self.total:
            try:
                from tqdm import tqdm
            except ImportError:  # pragma: no cover - the [sweep] extra
                return
            self._bar = tqdm(total=self.total, unit="run", file=sys.stderr, smoothing=0.05,
                             dynamic_ncols=True, disable=not sys.stderr.isatty())

    def update(self, row: Mapping[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") != "ok"
        if self._bar is not None:
            self._bar.update(1)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


@dataclass
class RunStats:
    executor: str
    workers: int
    rows: int = 0
    failed: int = 0
    wall_s: float = 0.0
    worker_restarts: int = 0
    extra: dict = field(default_factory=dict)


def pool_context():
    """The multiprocessing context of the local pool's workers: :data:`START_METHOD`, or
    ``spawn`` when ``OPENBLAS_NUM_THREADS`` is not 1.

    For ``forkserver``: the server, one per calling process, is started here if it is not
    running yet, preloading :data:`FORKSERVER_PRELOAD` (and ``distributed`` if this process has
    imported it), so that a later pool, or a Dask nanny asking for its own preload list, finds
    it running.  It is a fresh interpreter that imports only those modules, and so is
    single-threaded when it forks, as long as OpenBLAS runs one thread
    (``OPENBLAS_NUM_THREADS=1``, this package's default; with more, OpenBLAS starts its threads
    at import, and the workers are spawned instead).  A worker gets the caller's current
    working directory, ``sys.path`` and main module as under ``spawn``, and the caller's
    environment at the pool's start (:func:`_pool_main`); what the preloaded modules read at
    import keeps the server's values."""
    method = START_METHOD or "spawn"
    if method == "forkserver" and os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        method = "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver":
        from multiprocessing import forkserver

        mods = list(FORKSERVER_PRELOAD)
        if "distributed" in sys.modules:
            mods.append("distributed")
        ctx.set_forkserver_preload(mods)
        forkserver.ensure_running()
    return ctx


def _pool_main(conn, fn_path: str, environ=None) -> None:  # pragma: no cover - in the child
    if environ is not None and environ != os.environ:   # a forked worker: the caller's now
        os.environ.clear()
        os.environ.update(environ)
    quiet_stdout()
    fn = resolve(fn_path)
    while True:
        try:
            task = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if task is None:
            return
        conn.send((fn(task), peak_rss_mb()))   # the peak: what the loop left is in it already
        settle_heap()


class _Worker:
    def __init__(self, ctx, fn_path: str) -> None:
        self.conn, child = ctx.Pipe()
        environ = dict(os.environ) if ctx.get_start_method() != "spawn" else None
        self.proc = ctx.Process(target=_pool_main, args=(child, fn_path, environ), daemon=True)
        self.proc.start()
        child.close()
        self.task: Mapping | None = None
        self.started = 0.0
        self.rss_mb: float | None = None   # its peak resident memory at its last row

    def give(self, task: Mapping) -> None:
        self.task, self.started = task, time.perf_counter()
        self.conn.send(task)

    def stop(self, kill: bool = False) -> None:
        if kill:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5)
        self.conn.close()


def _death(proc) -> str:
    code = proc.exitcode
    if code is None:
        return "worker died"
    if code < 0:
        try:
            return f"worker died (signal {signal.Signals(-code).name})"
        except ValueError:
            return f"worker died (signal {-code})"
    return f"worker died (exit code {code})"


def run_local(tasks: list[Mapping], store: RowStore, workers: int, progress: Progress,
              fn_path: str = DEFAULT_TASK_FN, run_timeout_s: float | None = None) -> RunStats:
    stats = RunStats("local", workers)
    ctx = pool_context()
    pending = deque(tasks)
    pool = [_Worker(ctx, fn_path) for _ in range(min(workers, len(tasks)) or 0)]

    def finish(row):
        store.write(row)
        progress.update(row)
        stats.rows += 1
        stats.failed += row.get("status") != "ok"

    try:
        for w in pool:
            if pending:
                w.give(pending.popleft())
        while any(w.task is not None for w in pool):
            busy = [w for w in pool if w.task is not None]
            waits = [w.conn for w in busy] + [w.proc.sentinel for w in busy]
            timeout = None
            if run_timeout_s is not None:
                now = time.perf_counter()
                timeout = max(0.0, min(w.started + run_timeout_s - now for w in busy))
            ready = set(wait(waits, timeout=timeout))
            for i, w in enumerate(pool):
                if w.task is None:
                    continue
                row = None
                dead = False
                if w.conn in ready:
                    try:
                        row, w.rss_mb = w.conn.recv()
                    except (EOFError, OSError):
                        dead = True
                elif w.proc.sentinel in ready:
                    dead = True
                elif (run_timeout_s is not None
                      and time.perf_counter() - w.started > run_timeout_s):
                    w.stop(kill=True)
                    row = failed_row(w.task, f"TimeoutError: run exceeded --run-timeout "
                                     f"{run_timeout_s:g} s; worker killed",
                                     time.perf_counter() - w.started)
                    dead = True
                if dead and row is None:
                    w.proc.join(timeout=5)
                    row = failed_row(w.task, f"WorkerDied: {_death(w.proc)} while running "
                                     f"this task", time.perf_counter() - w.started)
                if row is None:
                    continue
                finish(row)
                if dead:
                    w.stop(kill=True)
                    stats.worker_restarts += 1
                    w = pool[i] = _Worker(ctx, fn_path)
                elif (pending and w.rss_mb is not None
                      and w.rss_mb > WORKER_MAX_RSS_MB):   # its diagrams' memory back
                    w.stop()
                    w = pool[i] = _Worker(ctx, fn_path)
                w.task = None
                if pending:
                    w.give(pending.popleft())
    finally:
        for w in pool:
            w.stop(kill=w.task is not None)
    return stats


def run_inline(tasks: list[Mapping], store: RowStore, progress: Progress,
               fn_path: str = DEFAULT_TASK_FN) -> RunStats:
    stats = RunStats("inline", 0)
    fn = resolve(fn_path)
    for task in tasks:
        row = fn(task)
        store.write(row)
        progress.update(row)
        stats.rows += 1
        stats.failed += row.get("status") != "ok"
    return stats


#: Dask's configuration keys of a client's TLS settings (also settable as environment variables
#: ``DASK_DISTRIBUTED__COMM__TLS__CA_FILE``, ``..._TLS__CLIENT__CERT``, ``..._TLS__CLIENT__KEY``).
DASK_TLS_KEYS = ("distributed.comm.tls.ca-file", "distributed.comm.tls.client.cert",
                 "distributed.comm.tls.client.key")


def dask_security(tls: Mapping[str, str | None] | None):
    """The client's ``distributed.security.Security`` for a ``tls://`` scheduler.

    ``tls``: ``{"ca_file", "cert", "key"}`` (PEM files; ``key`` None when the key is in the
    certificate file), or None: Dask's configuration (:data:`DASK_TLS_KEYS`), which is what a
    ``Client`` without ``security`` uses.  Encryption is required either way: the client does
    not fall back to an unencrypted connection."""
    from distributed.security import Security

    if tls is None:
        return Security(require_encryption=True)
    return Security(tls_ca_file=tls["ca_file"], tls_client_cert=tls["cert"],
                    tls_client_key=tls.get("key"), require_encryption=True)


def run_dask(tasks: list[Mapping], store: RowStore, progress: Progress, *,
             scheduler: str | None = None, local_workers: int | None = None,
             fn_path: str = DEFAULT_TASK_FN,
             worker_config: Mapping[str, Any] | None = None,
             tls: Mapping[str, str | None] | None = None) -> RunStats:
    """``worker_config``: dask settings of a LocalCluster (default :data:`DASK_WORKER_CONFIG`;
    ``{}``: Dask's defaults).  ``tls``: the client's certificates for a ``tls://`` scheduler
    (:func:`dask_security`)."""
    try:
        import logging

        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ValueError("the Dask executor needs dask[distributed]: pip install -e "
                         "\".[sweep]\"") from None
    cluster = None
    t_start = time.perf_counter()
    if local_workers is not None:
        config = DASK_WORKER_CONFIG if worker_config is None else worker_config
        method = "distributed.worker.multiprocessing-method"
        if config.get(method) == "forkserver":   # the fork server, pydrake and distributed in
            config = {**config, method: pool_context().get_start_method()}
        with dask.config.set(dict(config)):   # the nannies hand it to their workers
            cluster = LocalCluster(n_workers=local_workers, threads_per_worker=1,
                                   processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        kw = ({"security": dask_security(tls)} if str(scheduler).startswith("tls://")
              else {})
        try:
            client = Client(scheduler, timeout=30, **kw)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ValueError(f"--scheduler {scheduler!r}: cannot connect ({exc})") from None
    n_workers = len(client.scheduler_info().get("workers", {}))
    stats = RunStats("dask", n_workers)
    stats.extra["cluster_start_s"] = time.perf_counter() - t_start
    try:
        client.run(quiet_stdout)
        fn = resolve(fn_path)
        futures = {}
        for t in tasks:
            fut = client.submit(fn, dict(t), pure=False)
            futures[fut] = t
        for fut in as_completed(list(futures)):
            task = futures.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection, ...
                row = failed_row(task, f"{type(exc).__name__}: {exc}")
            store.write(row)
            progress.update(row)
            stats.rows += 1
            stats.failed += row.get("status") != "ok"
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return stats


def execute(tasks: Iterable[Mapping], store: RowStore, *, workers: int | None = None,
            scheduler: str | None = None, dask_local: int | None = None, quiet: bool = False,
            fn_path: str = DEFAULT_TASK_FN, run_timeout_s: float | None = None,
            dask_worker_config: Mapping[str, Any] | None = None,
            dask_tls: Mapping[str, str | None] | None = None) -> RunStats:
    """Run ``tasks`` on the chosen executor, writing each row to ``store`` as it completes."""
    tasks = list(tasks)
    progress = Progress(len(tasks), quiet=quiet)
    t0 = time.perf_counter()
    try:
        if scheduler is not None or dask_local is not None:
            stats = run_dask(tasks, store, progress, scheduler=scheduler,
                             local_workers=dask_local, fn_path=fn_path,
                             worker_config=dask_worker_config, tls=dask_tls)
        elif workers == 0:
            stats = run_inline(tasks, store, progress, fn_path=fn_path)
        else:
            stats = run_local(tasks, store, workers or os.cpu_count() or 1, progress,
                              fn_path=fn_path, run_timeout_s=run_timeout_s)
    finally:
        progress.close()
    stats.wall_s = time.perf_counter() - t0
    return stats
