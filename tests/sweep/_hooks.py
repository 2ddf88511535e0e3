"""Task functions for the sweep tests, resolved by name in the worker processes."""

import os

from aimpc_drake.sweep.worker import run_task


def crash_on_index_1(task):
    """Kills its worker process on scenario index 1 (as a segfault would): no row comes back."""
    if task["index"] == 1:
        os._exit(3)
    return run_task(task)


def raise_on_index_1(task):
    """Runs the real task, with the closed loop raising on scenario index 1."""
    if task["index"] == 1:
        task = dict(task, method="no-such-method")
    return run_task(task)


def dask_worker_settings(task):
    """The real task's row, plus the dask settings the worker process runs with."""
    import dask

    row = run_task(task)
    row["profile_enabled"] = bool(dask.config.get("distributed.worker.profile.enabled"))
    row["tick_interval"] = str(dask.config.get("distributed.admin.tick.interval"))
    return row


def environment_row(task):
    """A task's key columns without a closed loop, and where it ran: the worker's process id,
    its parent's, and the variable AIMPC_TEST_MARK of its environment."""
    from aimpc_drake.sweep.worker import base_row

    row = base_row(task)
    row.update(status="ok", pid=os.getpid(), ppid=os.getppid(),
               mark=os.environ.get("AIMPC_TEST_MARK"))
    return row


_BALLAST = []


def ballast_row(task):
    """``environment_row``, after keeping 40 MB more in this process (written, so resident),
    and with the process's peak resident memory before it [MB]."""
    from aimpc_drake.sweep.engine import peak_rss_mb

    rss = peak_rss_mb()
    _BALLAST.append(bytearray(b"\x01") * (40 * 1024 * 1024))
    row = environment_row(task)
    row["rss_before_mb"] = rss
    return row
