"""Benchmark the MIQP backends on the same recorded instances and write ``bench.json``.

Every backend solves the same sequence of joint-MIQP instances (the states of closed-loop runs of
scenarios A, B, C) for each horizon N; see :mod:`aimpc_drake.cli.bench`.  Writes
``OUT/bench.json`` (the dict returned by ``aimpc_drake.cli.bench.benchmark``) and ``OUT/bench.txt``
(the text table).  Plot it with ``analysis/plot_bench.py --out OUT``.

Usage::

    python analysis/bench_solvers.py [--quick] [--out DIR] [--horizons 10,15,20,30,45]
                                     [--backends bnb,gurobipy,drake-bnb]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aimpc_drake.cli.bench import DEFAULT_HORIZONS, benchmark, format_table
from aimpc_drake.cli import c_stdout_to_stderr, jsonable


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="horizons 10,15 and 6 steps per scenario")
    p.add_argument("--out", default="results/bench", metavar="DIR")
    p.add_argument("--horizons", default=None, metavar="N1,N2,...")
    p.add_argument("--backends", default=None, metavar="B1,B2,...")
    a = p.parse_args(argv)
    horizons = (tuple(int(x) for x in a.horizons.split(",")) if a.horizons
                else ((10, 15) if a.quick else DEFAULT_HORIZONS))
    backends = tuple(a.backends.split(",")) if a.backends else None
    with c_stdout_to_stderr():
        res = benchmark(horizons=horizons, backends=backends, steps=6 if a.quick else None,
                        progress=lambda line: print(line, file=sys.stderr, flush=True))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(jsonable(res), indent=1))
    (out / "bench.txt").write_text(format_table(res) + "\n")
    print(format_table(res))
    print(f"wrote {out / 'bench.json'} and {out / 'bench.txt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
