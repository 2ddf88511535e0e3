"""Progress bars for long commands: tqdm on stderr when stderr is a terminal; silent with
``--json``, when stderr is not a terminal (a pipe, a file, CI), or with ``AIMPC_NO_PROGRESS=1``."""

from __future__ import annotations

import os
import sys


def progress_enabled(json_mode: bool = False, stream=None) -> bool:
    stream = sys.stderr if stream is None else stream
    if json_mode or os.environ.get("AIMPC_NO_PROGRESS"):
        return False
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def progress_bar(total: float, desc: str, json_mode: bool = False, unit: str = "it",
                 stream=None):
    """A ``tqdm`` bar (a no-op one when disabled); use as a context manager."""
    from tqdm import tqdm

    stream = sys.stderr if stream is None else stream
    return tqdm(total=total, desc=desc, unit=unit, file=stream, leave=False,
                disable=not progress_enabled(json_mode, stream), dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} {unit} [{elapsed}<{remaining}]")


def sim_progress(bar):
    """A ``progress(t, T)`` callback for ``run_closed_loop`` that moves ``bar`` to t."""
    def cb(t: float, T: float) -> None:
        bar.update(max(0.0, t - bar.n))
    return cb
