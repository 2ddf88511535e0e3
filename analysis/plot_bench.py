"""Plot ``bench.json`` (from ``analysis/bench_solvers.py``): median solve time vs horizon N.

One line per backend, log scale, p95 as error bar tops; rows the backend skipped are left out
(their note is in ``bench.txt``).  Writes ``OUT/bench_median_time.png``.

Usage::

    python analysis/plot_bench.py [--out DIR]     # reads DIR/bench.json
    python analysis/plot_bench.py --quick ...     # same (accepted for uniformity)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="results/bench", metavar="DIR")
    p.add_argument("--quick", action="store_true", help="no effect (the plot is fast)")
    a = p.parse_args(argv)
    out = Path(a.out)
    res = json.loads((out / "bench.json").read_text())
    fig, ax = plt.subplots(figsize=(6, 4))
    for b in res["settings"]["backends"]:
        rows = [r for r in res["table"] if r["backend"] == b and r["n_instances"]]
        if not rows:
            continue
        N = [r["N"] for r in rows]
        med = [r["median_ms"] for r in rows]
        p95 = [r["p95_ms"] for r in rows]
        label = b + (" (node-limited)" if b == "drake-bnb" else "")
        ax.errorbar(N, med, yerr=[[0] * len(med), [q - m for q, m in zip(p95, med)]],
                    marker="o", capsize=3, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("horizon N")
    ax.set_ylabel("solve time per MPC step [ms] (median, bar to p95)")
    ax.set_title("joint MIQP, same instances (scenarios " + ",".join(res["settings"]["scenarios"])
                 + ")")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = out / "bench_median_time.png"
    fig.savefig(path, dpi=120)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
