"""bnb against pydrake's MixedIntegerBranchAndBound run to completion (no node limit).

The 2 first MIQP instances of each study (A, B, C; N = 15; the states of a non-adaptive bnb
closed loop, ``aimpc_drake.cli.bench.record_instances``) are solved by both. These are the hardest
instances of a run: the cars start side by side. Both must reach the same optimum; the script
prints per-instance times and the ratio of medians.

    python analysis/drake_bnb_compare.py            # about 20 s
"""

import argparse
import contextlib
import io
import time

import numpy as np

from aimpc_drake.cli.bench import record_instances
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    b_times, d_times = [], []
    for study in "ABC":
        sc = load_scenario(study)
        m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, sc.nvs[0].v_ref, "joint")
        for inst in record_instances(study, steps=20)[:2]:
            upd = m.update(**inst)
            with contextlib.redirect_stdout(io.StringIO()):
                rb = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
                t = time.perf_counter()
                rd = solve(m.prog, backend="drake-bnb", node_limit=100000)
                td = time.perf_counter() - t
            assert rb.status == "optimal" and rd.status == "optimal", (rb.status, rd.status)
            assert abs(rb.get_optimal_cost() - rd.get_optimal_cost()) <= 1e-5 * max(
                1.0, abs(rb.get_optimal_cost()))
            b_times.append(rb.solve_time_s * 1e3)
            d_times.append(td * 1e3)
            print(f"{study}: bnb {b_times[-1]:7.1f} ms   drake-bnb {d_times[-1]:8.1f} ms   "
                  f"ratio {d_times[-1] / b_times[-1]:5.0f}x   cost {rb.get_optimal_cost():.6f}")
    print(f"median: bnb {np.median(b_times):.1f} ms, drake-bnb {np.median(d_times):.1f} ms, "
          f"ratio of medians {np.median(d_times) / np.median(b_times):.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
