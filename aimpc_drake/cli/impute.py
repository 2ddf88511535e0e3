"""``aimpc impute``: impute an NV's cost weights from a recorded trajectory."""

from __future__ import annotations

import json
import sys

from ..formulations.imputation import KEEPOUT_CLOSE, impute_csv
from ..params import DT_RANGE_S, VehicleParams
from ._common import c_stdout_to_stderr, finite_float, jsonable


def cmd_impute(args) -> int:
    window = args.window
    if window != "full":
        try:
            window = int(window)
        except ValueError:
            raise ValueError(f"--window {args.window!r}: an integer r >= 1 or 'full'") from None
        if window < 1:
            raise ValueError(f"--window {window}: must be >= 1")
    if not DT_RANGE_S[0] <= args.dt <= DT_RANGE_S[1]:
        raise ValueError(f"--dt {args.dt}: allowed [{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}] s")
    vmax = VehicleParams().v_admissible_max()
    if not 0 <= args.v_ref <= vmax:
        raise ValueError(f"--v-ref {args.v_ref}: allowed [0, {vmax:g}] m/s (admissible "
                         f"envelope)")
    with c_stdout_to_stderr():
        out = impute_csv(args.csv, dt=args.dt, v_ref=args.v_ref, window=window, fit=args.fit)
    out["warnings"] = impute_warnings(out)
    if args.json:
        print(json.dumps(jsonable(out)))
    else:
        print_impute_summary(out)
        for w in out["warnings"]:
            print(f"aimpc: warning: {w}", file=sys.stderr)
    return 0


def impute_warnings(out: dict) -> list[str]:
    """What a user of the estimate should not miss: the keep-out around the ego missing from
    the fit (no ego columns), or the ego near it in some windows.  In ``--json`` the
    ``warnings`` list; in text, lines on stderr."""
    near = out["keepout_near_history"]
    n_near = sum(bool(c) for c in near)
    if not out["keepout_in_fit"]:
        return ["no ego_s,ego_v,ego_l columns: the NV's keep-out around the ego is not in the "
                "fit; a window in which it acted is fitted as if it had not (add the ego "
                "columns, e.g. from `aimpc run --impute-csv`)"]
    if n_near:
        return [f"in {n_near} of {len(near)} windows the ego came near the NV's keep-out "
                f"(ellipse value < {KEEPOUT_CLOSE:g}): it is in the fit, linearised at the "
                f"observed point; its estimate is as good as that linearisation"]
    return []


def print_impute_summary(out: dict) -> None:
    """One line per window (its estimate and, as in ``aimpc run --json``, its status name),
    then what was held (the warnings go to stderr: :func:`impute_warnings`)."""
    statuses = out["status_history"]
    near = out["keepout_near_history"]
    held = 0
    for row, status, close in zip(out["alpha_history"], statuses, near):
        note = f"  {status}"
        if status.startswith("KEPT_"):  # the previous estimate is kept
            held += 1
            note += ": held, this window was not fitted"
        elif status == "HIGH_RESIDUAL":
            note += ": fitted, but the fit leaves a high residual"
        if close:
            note += "; ego near the keep-out"
        print(f"t = {row[0]:7.2f} s  alpha = ({row[1]:.3f}, {row[2]:.3f}, "
              f"{row[3]:.3f}){note}")
    a = out["alpha_final"]
    print(f"final: alpha_s = {a[0]:.3f}, alpha_v = {a[1]:.3f}, alpha_a = {a[2]:.3f}")
    if held:
        prior = (" (windows before the first fit hold the initial estimate, equal weights)"
                 if statuses[0].startswith("KEPT_") else "")
        print(f"{held} of {len(statuses)} windows were not fitted and hold the previous "
              f"estimate{prior}")


def add_parser(sub) -> None:
    im = sub.add_parser("impute", help="impute an NV's cost weights from a recorded trajectory")
    im.add_argument("csv", help="CSV with columns t,s,v,a (optional ego_s,ego_v,ego_l)")
    im.add_argument("--dt", type=finite_float, required=True, metavar="S",
                    help="sampling time of the file")
    im.add_argument("--v-ref", type=finite_float, required=True, metavar="M_S",
                    help="the NV's reference speed")
    im.add_argument("--window", default="3", metavar="R",
                    help="observation window r (samples r+1), or 'full' for one fit")
    im.add_argument("--fit", default="window", choices=("window", "receding"),
                    help="window: the paper's open-loop fit; receding: every command the first "
                         "input of the NV's horizon-T MPC (exact for a receding-horizon NV)")
    im.add_argument("--json", action="store_true")
    im.set_defaults(func=cmd_impute)
