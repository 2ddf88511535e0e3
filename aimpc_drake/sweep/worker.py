"""The task every executor runs: one scenario x method -> one plain row.

``run_task`` takes and returns plain data (dicts of numbers and strings), so the same function
runs in the calling process, in a local pool process and on a Dask worker.  Each process (each
thread, for a multi-threaded Dask worker) keeps one :class:`~aimpc_drake.sweep.runner.LoopRunner`
per (backend, time limit): its Drake diagrams are built there on first use and re-used by
resetting their Context.  An exception in a run becomes a failed row carrying the error, so the
sweep goes on.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
import traceback
from typing import Any, Mapping

from ..params import scenario_from_dict
from .rows import result_row, scenario_columns
from .runner import LoopRunner
from .space import n_nv_of

_local = threading.local()
ERROR_MAX_CHARS = 2000  # a failed row keeps the error's last frames, not megabytes


def _runner(backend: str, time_limit_s: float | None):
    runners = getattr(_local, "runners", None)
    if runners is None:
        runners = _local.runners = {}
    key = (backend, time_limit_s)
    if key not in runners:
        runners[key] = LoopRunner(backend, time_limit_s)
    return runners[key]


def base_row(task: Mapping[str, Any]) -> dict[str, Any]:
    """Key, provenance and scenario columns of a task's row (also of a failed one)."""
    row = {
        "scenario_id": task["scenario_id"], "method": task["method"],
        "index": task["index"], "seed": task.get("seed"), "scenario_hash": task["hash"],
        "backend": task["backend"], "time_limit_s": task.get("time_limit_s"),
        "base_scenario": task.get("base_scenario"), "n_nv": n_nv_of(task["scenario"]),
        **{k: v for k, v in (task.get("meta") or {}).items()},
        "scenario_json": json.dumps(task["scenario"], sort_keys=True),
    }
    row.update(scenario_columns(task["scenario"]))
    return row


def failed_row(task: Mapping[str, Any], error: str, wall_s: float | None = None) -> dict:
    row = base_row(task)
    row.update({"status": "failed", "error": error[-ERROR_MAX_CHARS:], "wall_s": wall_s,
                "worker": f"{socket.gethostname()}:{os.getpid()}"})
    return row


def run_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one closed loop; never raises for a failing run (the row says ``failed``)."""
    t0, c0 = time.perf_counter(), time.thread_time()
    try:
        runner = _runner(task["backend"], task.get("time_limit_s"))
        scenario = scenario_from_dict(task["scenario"])
        res = runner.run(scenario, task["method"])
        row = base_row(task)
        row.update(result_row(res, task["scenario"]))
        row.update({"status": "ok", "error": None})
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not the sweep's end
        tb = traceback.format_exc(limit=-3)
        return failed_row(task, f"{type(exc).__name__}: {exc}\n{tb}", time.perf_counter() - t0)
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.thread_time() - c0   # this thread's CPU time: the run without waits
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["worker_builds"] = runner.builds
    return row
