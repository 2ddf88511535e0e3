"""What one compiled kernel would cost against its numpy form: the node QP's dual bound.

The closed loop's remaining time is Python around small arrays, spread over many functions
(docs/performance.md, "What bounds the ratio").  This probe measures the size of the lever a
compiled form would pull on one of them, without changing the package: it records the dense
engine's dual-bound calls (``DaqpQP.dual_bound``, the certified lower bound of every solved
node QP) in a few closed loops of the default sweep, then times each recorded call in the
package's numpy form and in a numba-compiled transcription of the same arithmetic, and reports
the largest relative difference of their bounds (summation order: round-off).

numba is not a dependency of the package; the probe needs it (``pip install numba``)::

    python analysis/compiled_kernel_probe.py [--loops 2] [--calls 200]
"""

from __future__ import annotations

import argparse
import sys
import time
import timeit


def _kernel():
    import numba
    import numpy as np

    @numba.njit(cache=False)
    def dual_bound(x, y0, L, U, H, AT, q, c, bounded, row_of, Ax):
        # The arithmetic of OsqpQP.dual_bound (cert=False) on the dense engine's matrices.
        y = y0.copy()
        for i in range(y.size):
            if (not np.isfinite(U[i]) and y[i] > 0) or (not np.isfinite(L[i]) and y[i] < 0):
                y[i] = 0.0
        Px = H @ x
        r = Px + q + AT @ y
        for k in range(bounded.size):
            j = bounded[k]
            row = row_of[j]
            ynew = y[row] - r[j]
            if not np.isfinite(U[row]):
                ynew = min(ynew, 0.0)
            if not np.isfinite(L[row]):
                ynew = max(ynew, 0.0)
            r[j] += ynew - y[row]
            y[row] = ynew
        h = 0.0
        for i in range(y.size):
            if y[i] > 0 and np.isfinite(U[i]):
                h += y[i] * U[i]
            elif y[i] < 0 and np.isfinite(L[i]):
                h += y[i] * L[i]
        xmax = 0.0
        for i in range(x.size):
            xmax = max(xmax, abs(x[i]))
        pen = 0.0
        for i in range(r.size):
            pen += abs(r[i])
        pen *= 10.0 * (1.0 + xmax)
        return 0.5 * (x @ Px) + q @ x + c + y @ Ax - h - pen

    return dual_bound


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loops", type=int, default=2, help="closed loops to record from")
    ap.add_argument("--calls", type=int, default=200, help="dual-bound calls to time at most")
    a = ap.parse_args(argv)
    if a.loops < 1 or a.calls < 1:
        print("compiled_kernel_probe: --loops and --calls must be at least 1", file=sys.stderr)
        return 2
    try:
        t0 = time.perf_counter()
        import numba  # noqa: F401
        t_import = time.perf_counter() - t0
    except ImportError:
        print("compiled_kernel_probe: needs numba (pip install numba); the package does not",
              file=sys.stderr)
        return 2
    import numpy as np

    import aimpc_drake.solvers.daqp_qp as dq
    from aimpc_drake.sweep.space import build_scenarios
    from aimpc_drake.sweep.study import plan, provenance
    from aimpc_drake.sweep.worker import run_task

    calls = []
    numpy_form = dq.DaqpQP.dual_bound

    def recording(self, x, y, L, U, cert=False, Ax=None):
        if not cert and len(calls) < a.calls:
            calls.append((self, x.copy(), y.copy(), L.copy(), U.copy(),
                          self._Adense @ x if Ax is None else Ax.copy()))
        return numpy_form(self, x, y, L, U, cert=cert, Ax=Ax)

    dq.DaqpQP.dual_bound = recording
    try:
        scenarios, _ = build_scenarios(samples=a.loops, seed=0)
        for task in plan(scenarios, ["aimpc"], "bnb", None, provenance())[:a.loops]:
            run_task(task)
    finally:
        dq.DaqpQP.dual_bound = numpy_form
    if not calls:
        print("compiled_kernel_probe: no dual-bound call recorded", file=sys.stderr)
        return 1

    kernel = _kernel()
    t0 = time.perf_counter()
    eng, x, y, L, U, Ax = calls[0]
    kernel(x, y, L, U, eng._H, np.ascontiguousarray(eng._Adense.T), eng._f,
           float(eng.data.c), eng.bounded, eng.row_of, Ax)
    t_compile = time.perf_counter() - t0
    t_np = t_nb = 0.0
    worst = 0.0
    for eng, x, y, L, U, Ax in calls:
        args = (x, y, L, U, eng._H, np.ascontiguousarray(eng._Adense.T), eng._f,
                float(eng.data.c), eng.bounded, eng.row_of, Ax)
        lb_np = numpy_form(eng, x, y, L, U, Ax=Ax)
        lb_nb = kernel(*args)
        worst = max(worst, abs(lb_np - lb_nb) / max(1.0, abs(lb_np)))
        t_np += min(timeit.repeat(lambda: numpy_form(eng, x, y, L, U, Ax=Ax), number=200,
                                  repeat=3)) / 200
        t_nb += min(timeit.repeat(lambda: kernel(*args), number=200, repeat=3)) / 200
    n = len(calls)
    print(f"{n} dual-bound calls of {a.loops} aimpc loops (rows x variables: "
          f"{calls[0][2].size} x {calls[0][1].size})")
    print(f"per call: numpy {1e6 * t_np / n:.1f} us, numba {1e6 * t_nb / n:.1f} us "
          f"({t_np / t_nb:.1f}x); largest relative difference of the bounds {worst:.1e}")
    print(f"numba: import {t_import:.2f} s, compiling this kernel {t_compile:.2f} s "
          f"(once per process without a disk cache)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
