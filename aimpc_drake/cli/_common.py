"""Helpers shared by the ``aimpc`` commands: argument types, the one-line error convention,
JSON output and keeping C libraries' prints off stdout."""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import math
import os
import sys
from pathlib import Path

from ..methods import METHODS, parse_method
from ..solvers import BACKENDS, available_backends

EXIT_BAD_INPUT = 2


class Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: exit 2 with one line
        self.exit(EXIT_BAD_INPUT, f"aimpc: error: {message}\n")


def floats3_of(names: str):
    """An argparse type: three comma-separated numbers, called ``names`` in its message."""
    def parse(text: str) -> tuple[float, float, float]:
        try:
            vals = tuple(float(x) for x in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers "
                                             f"{names}") from None
        if len(vals) != 3:
            raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers {names}")
        return vals
    return parse


floats3 = floats3_of("QS,QV,QA")  # the NV weights


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def method_arg(text: str) -> str:
    """argparse type of ``--method``: a name in METHODS or ``fixed:QS,QV,QA``."""
    try:
        parse_method(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


METHOD_HELP = (f"{', '.join(METHODS)} or fixed:QS,QV,QA (the joint MIQP with those NV "
               f"weights; oracle: with the NV's true weights)")


def jsonable(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    return obj


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def c_stdout_to_stderr():
    """Send anything C libraries write to file descriptor 1 (e.g. OSQP's polishing notes) to
    stderr while computing, so that stdout carries only our output (one JSON object)."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real stdout (e.g. captured by a test harness)
        with contextlib.redirect_stdout(sys.stderr):
            yield
        return
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):  # PySys_WriteStdout goes here
            yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()  # C's stdout buffer must drain into stderr before fd 1 is restored
        os.dup2(saved, 1)
        os.close(saved)


def check_backend(name: str) -> None:
    """``ValueError`` unless ``name`` is ``auto`` or a backend usable here."""
    if name == "auto":
        return
    if name not in BACKENDS:
        raise ValueError(f"--backend {name!r}: allowed auto, {', '.join(BACKENDS)}")
    if name not in available_backends():
        raise ValueError(f"backend {name!r} is not available here; available: "
                         f"{', '.join(available_backends())}")


def check_time_limit(value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"--time-limit = {value!r} is out of range: allowed a finite "
                         f"number > 0 s (omit it for the scenario's ego_mpc.solve_time_limit_s)")


def check_output_file(option: str, path, suffixes: tuple[str, ...]) -> Path:
    """``ValueError`` (one line) unless ``path`` ends in one of ``suffixes`` and its folder
    can be created; called before a run so a typo costs nothing."""
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ValueError(f"{option} {str(path)[:120]!r}: the file must end in "
                         f"{' or '.join(suffixes)}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{option} {str(path)[:120]!r}: cannot create its folder "
                         f"({exc.strerror or exc})") from None
    if p.is_dir():
        raise ValueError(f"{option} {str(path)[:120]!r} is a directory")
    return p


def prepare_out_dir(path: str | os.PathLike | None) -> Path | None:
    """Create ``--out`` before any work is done; ``ValueError`` if it cannot be written."""
    if path is None:
        return None
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".aimpc-write-test"
        probe.write_text("")
        probe.unlink()
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ValueError(f"--out {str(path)[:120]!r}: cannot create or write the directory "
                         f"({reason})") from None
    return out


def fixed2(x: float) -> str:
    """Two decimals without a "-0.00" (a round-off below the last digit is not a sign)."""
    text = f"{x:.2f}"
    return "0.00" if text == "-0.00" else text
