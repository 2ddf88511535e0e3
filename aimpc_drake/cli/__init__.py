"""Command-line interface: ``aimpc run | sumo | diagram | impute | reproduce | bench | sweep |
humans``.

One module per command (``add_parser`` registers it, ``cmd_*`` runs it); shared helpers in
:mod:`aimpc_drake.cli._common`.  Bad input (scenario files, arguments) gives one line on stderr
naming the field and what is allowed, and exit status 2; never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys

import matplotlib

# The commands write figures to files and never show them: a file backend whatever the
# display (the library itself leaves the backend to its caller, e.g. a notebook's inline one).
matplotlib.use("Agg")

from . import bench, diagram, humans, impute, reproduce, run, sumo, sweep
from ._common import (EXIT_BAD_INPUT, Parser, c_stdout_to_stderr, check_backend,
                      check_time_limit, finite_float, jsonable, prepare_out_dir)

__all__ = ["main", "build_parser", "EXIT_BAD_INPUT", "c_stdout_to_stderr", "check_backend",
           "check_time_limit", "finite_float", "jsonable", "prepare_out_dir"]


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="aimpc", description="Adaptive interactive mixed-integer MPC for "
               "highway merging, on Drake.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in (run, sumo, diagram, impute, reproduce, bench, sweep, humans):
        command.add_parser(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except ValueError as exc:
        print(f"aimpc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `aimpc run --json | head`: the reader left; no traceback
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 1
    except (OSError, MemoryError) as exc:  # the machine, not the input: one line, status 1
        print(f"aimpc: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1

