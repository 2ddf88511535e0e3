"""The script behind ``docs/figures``: the paper's studies A, B, C, their tables and figures.

Runs the same code as ``aimpc reproduce`` (``aimpc_drake.cli.reproduce``) with one parameter set
(the library's defaults; no study is special-cased) and writes into ``--out``:

* one figure per row (``study{A,B,C}_{method}.png``: top view, speed, acceleration, jerk, lane
  position), one imputation history per study with the true weights dashed
  (``study{X}_imputation.png``), and study B's motion comparison
  (``studyB_motion_comparison.png``), one per paper figure;
* ``reproduce.json`` (the same object as ``aimpc reproduce --json``) and ``tables.txt`` (the
  tables in the paper's layout, ours beside the paper's).

Usage::

    python analysis/reproduce_figures.py --out docs/figures            # all three studies
    python analysis/reproduce_figures.py --studies B --out /tmp/figs    # one study
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from aimpc_drake.cli import jsonable  # noqa: E402
from aimpc_drake.cli.reproduce import format_tables, make_figures, run_studies, to_json  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/figures", metavar="DIR")
    ap.add_argument("--studies", default="A,B,C", help="comma-separated subset of A,B,C")
    ap.add_argument("--backend", default="bnb")
    a = ap.parse_args(argv)
    studies = tuple(s.strip().upper() for s in a.studies.split(",") if s.strip())
    bad = [s for s in studies if s not in ("A", "B", "C")]
    if bad or not studies:
        print(f"--studies {a.studies!r}: allowed a comma-separated subset of A,B,C",
              file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):
        result = run_studies(backend=a.backend, studies=studies)
        result["figures"] = make_figures(result, out)
    (out / "reproduce.json").write_text(json.dumps(jsonable(to_json(result)), indent=1))
    text = format_tables(result["tables"], result["comparisons"])
    (out / "tables.txt").write_text(text + "\n")
    print(text)
    print(f"\n{len(result['figures'])} figures, reproduce.json and tables.txt in {out} "
          f"({result['wall_time_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
