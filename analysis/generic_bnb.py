"""The generic branch-and-bound on the random MIQPs of the tests (up to 30 binaries), against
gurobipy and its own OSQP engine, in one run (the target: each proven under a second of CPU).

    python analysis/generic_bnb.py [--out results/generic_bnb]

Programs (``aimpc_drake.solvers.random_miqp``, as the tests build them):

* ``enum<s>``: tests/solvers/test_bnb.py::test_bnb_matches_enumeration, seeds 0-9 (4-8 binaries);
* ``cmp<s>``: the gurobipy/SCIP comparison instances, seeds 0-2 (12 continuous, 30 binaries);
* ``hard``: the time-limit test's instance (20 continuous, 30 binaries, 40 rows);
* ``mpc<s>``: ``mpc_miqp(s, N=30)``, seeds 0-2 (214 variables, 30 big-M binaries, dynamics
  equalities; the generic tree condenses it to 90 variables);
* ``rand<s>``: 10 further random MIQPs, 20-29 binaries (seeds 200-209).

Each is solved by ``bnb`` (default engine: DAQP on the condensed program), by ``bnb`` with the
OSQP engine (``solve_bnb_data(..., engine="osqp")``, limit 20 s) and by gurobipy.  Writes
``OUT/generic_bnb.json`` and prints a table; wall and process CPU time are recorded, and the
load average with them.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from aimpc_drake.solvers import available_backends, extract, solve
from aimpc_drake.solvers.bnb import solve_bnb_data
from aimpc_drake.solvers.random_miqp import build_prog, mpc_miqp, random_miqp

OSQP_LIMIT_S = 20.0


def programs():
    out = []
    for s in range(10):
        d = random_miqp(s, nc=3 + s % 3, nb=4 + s % 5, n_ineq=5, n_eq=1 + s % 2)
        out.append((f"enum{s}", d["nb"], build_prog(d)[0]))
    for s in range(3):
        d = random_miqp(100 + s, nc=12, nb=30, n_ineq=4, n_eq=1)
        out.append((f"cmp{s}", 30, build_prog(d)[0]))
    d = random_miqp(1, nc=20, nb=30, n_ineq=40, n_eq=3)
    out.append(("hard", 30, build_prog(d)[0]))
    for s in range(3):
        out.append((f"mpc{s}", 30, mpc_miqp(s, N=30)[0]))
    for s in range(10):
        d = random_miqp(200 + s, nc=10, nb=20 + s, n_ineq=8, n_eq=1)
        out.append((f"rand{s}", 20 + s, build_prog(d)[0]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/generic_bnb")
    a = ap.parse_args()
    rows = []
    load0 = os.getloadavg()[0]
    grb = "gurobipy" in available_backends()
    for name, nb, prog in programs():
        row = dict(name=name, binaries=nb, n=prog.num_vars())
        c0 = time.process_time()
        r = solve(prog, backend="bnb")
        row.update(bnb_status=r.status, bnb_ms=1e3 * r.solve_time_s, bnb_nodes=int(r.nodes),
                   bnb_cpu_ms=1e3 * (time.process_time() - c0),
                   bnb_cost=r.get_optimal_cost() if r.is_success() else None)
        data = extract(prog)
        t = time.perf_counter()
        o = solve_bnb_data(data, time_limit_s=OSQP_LIMIT_S, engine="osqp")
        row.update(osqp_status=o.status, osqp_ms=1e3 * (time.perf_counter() - t),
                   osqp_nodes=int(o.nodes))
        if grb:
            c0 = time.process_time()
            g = solve(prog, backend="gurobipy", time_limit_s=60)
            row.update(grb_status=g.status, grb_ms=1e3 * g.solve_time_s,
                       grb_cpu_ms=1e3 * (time.process_time() - c0),
                       grb_cost=g.get_optimal_cost() if g.is_success() else None)
            if row["bnb_cost"] is not None and row["grb_cost"] is not None:
                row["rel_diff"] = abs(row["bnb_cost"] - row["grb_cost"]) / max(
                    1.0, abs(row["grb_cost"]))
        rows.append(row)
        print(f"{name:7s} {nb:2d} bin  bnb {r.status:8s} {row['bnb_ms']:8.1f} ms "
              f"(cpu {row['bnb_cpu_ms']:7.1f}) "
              f"({row['bnb_nodes']} nodes)  osqp-engine {o.status:24s} {row['osqp_ms']:8.1f} ms"
              + (f"  gurobipy {row['grb_status']} {row['grb_ms']:.1f} ms" if grb else ""),
              flush=True)
    load1 = os.getloadavg()[0]
    t = np.array([r["bnb_ms"] for r in rows])
    c = np.array([r["bnb_cpu_ms"] for r in rows])
    res = dict(load1=[load0, load1], rows=rows,
               bnb_ms=dict(median=float(np.median(t)), max=float(t.max())),
               bnb_cpu_ms=dict(median=float(np.median(c)), max=float(c.max())),
               n_over_1s_cpu=int(sum(r["bnb_cpu_ms"] > 1000 for r in rows)),
               n_proven=int(sum(r["bnb_status"] == "optimal" for r in rows)),
               n_over_1s=int(sum(r["bnb_ms"] > 1000 for r in rows)),
               max_rel_diff=max((r.get("rel_diff", 0.0) for r in rows), default=0.0))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "generic_bnb.json").write_text(json.dumps(res, indent=1))
    print(f"\n{len(rows)} programs; bnb proven {res['n_proven']}, over 1 s: {res['n_over_1s']}, "
          f"median {res['bnb_ms']['median']:.1f} ms, max {res['bnb_ms']['max']:.1f} ms; CPU time: "
          f"median {res['bnb_cpu_ms']['median']:.1f} ms, max {res['bnb_cpu_ms']['max']:.1f} ms, "
          f"over 1 s: {res['n_over_1s_cpu']}; "
          f"largest cost difference to gurobipy {res['max_rel_diff']:.1e}; load average "
          f"{load0:.1f} -> {load1:.1f}")


if __name__ == "__main__":
    main()
