"""Which inverse problem explains closed-loop data?

Runs a scenario closed loop, takes the NV's states and the ego's states at the sampling instants,
and fits the NV's weights three ways against the truth ``nv_mpc.q``:

* the receding-horizon inverse problem (``impute_receding``: every command the first input of
  the NV's horizon-T MPC) over the whole run, with and without the ego;
* the paper's open-loop window fit (``impute_weights``, keep-out included) over the whole run;
* both on every sliding window of r = 3 and r = 6 (as the online estimator sees them).

    python analysis/receding_fit.py --out results/receding_fit    # A, B, C (docs/imputation.md)
    python analysis/receding_fit.py --scenario C --out /tmp/fit    # C's NV (0, 0.5, 0.5)
    python analysis/receding_fit.py --scenario A --method cv --out /tmp/fit

Prints one block per scenario and writes them to ``OUT/receding_fit.txt``, the numbers to
``OUT/receding_fit.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from aimpc_drake.formulations.imputation import impute_receding, impute_weights
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop


def study(name: str, method: str, backend: str) -> dict:
    sc = load_scenario(name)
    veh, dt, v_ref, q = sc.vehicle, sc.dt_s, sc.nvs[0].v_ref, np.asarray(sc.nvs[0].q)
    ko = (sc.nv_mpc.ellipse_a_m, sc.nv_mpc.ellipse_b_lanes)
    run = run_closed_loop(sc, method, backend=backend)
    idx = [int(np.argmin(np.abs(run.t - s.t))) for s in run.steps] + [len(run.t) - 1]
    t, X, E = run.t[idx], run.nv[0][idx], run.ego[idx]
    s_ref0 = float(X[0, 0] - v_ref * t[0])
    out = {"scenario": name, "method": method, "truth": q.tolist(),
           "nv_status_counts": run.nv_status_counts(0)}
    t0 = time.perf_counter()
    f = impute_receding(X, t, veh, dt, v_ref, s_ref0, E, T=sc.nv_mpc.T, keepout=ko)
    out["receding_full"] = {"alpha": f.alpha.tolist(), "err": float(np.max(np.abs(f.alpha - q))),
                            "rms_u": f.rms_u, "status": f.status, "steps": f.steps,
                            "detail": f.detail, "time_s": time.perf_counter() - t0}
    f0 = impute_receding(X, t, veh, dt, v_ref, s_ref0, T=sc.nv_mpc.T)
    out["receding_full_no_ego"] = {"alpha": f0.alpha.tolist(),
                                   "err": float(np.max(np.abs(f0.alpha - q))),
                                   "rms_u": f0.rms_u, "status": f0.status}
    w = impute_weights(X, t, veh, dt, v_ref, s_ref0, E, keepout=ko)
    out["window_full"] = {"alpha": w.alpha.tolist(), "err": float(np.max(np.abs(w.alpha - q))),
                          "residual": w.residual, "status": w.status}
    for r in (3, 6):
        rows = []
        for k in range(r, len(t)):
            sl = slice(k - r, k + 1)
            t1 = time.perf_counter()
            g = impute_receding(X[sl], t[sl], veh, dt, v_ref, s_ref0, E[sl], T=sc.nv_mpc.T,
                                keepout=ko, grid=10)
            el = time.perf_counter() - t1
            h = impute_weights(X[sl], t[sl], veh, dt, v_ref, s_ref0, E[sl], keepout=ko)
            rows.append({"t": float(t[k]), "rh_err": float(np.max(np.abs(g.alpha - q))),
                         "rh_status": g.status, "rh_rms_u": g.rms_u, "rh_time_s": el,
                         "win_err": float(np.max(np.abs(h.alpha - q))),
                         "win_status": h.status, "win_high_residual": h.high_residual,
                         "win_keepout_near": h.keepout_near})
        out[f"windows_r{r}"] = rows
    return out


def report(o: dict) -> str:
    lines = [f"{o['scenario']} ({o['method']}): truth {o['truth']}, NV statuses "
             f"{o['nv_status_counts']}"]
    f = o["receding_full"]
    lines.append(f"  receding, whole run: alpha {np.round(f['alpha'], 6).tolist()} err "
                 f"{f['err']:.1e} rms_u {f['rms_u']:.1e} m/s^2 {f['status']} ({f['steps']} "
                 f"steps, {f['time_s']:.1f} s) {f['detail']}")
    f = o["receding_full_no_ego"]
    lines.append(f"  receding, ego ignored: alpha {np.round(f['alpha'], 3).tolist()} err "
                 f"{f['err']:.2f} rms_u {f['rms_u']:.1e} {f['status']}")
    w = o["window_full"]
    lines.append(f"  window fit, whole run: alpha {np.round(w['alpha'], 3).tolist()} err "
                 f"{w['err']:.2f} residual {w['residual']:.1e} {w['status']}")
    for r in (3, 6):
        rows = o[f"windows_r{r}"]
        ok = [x for x in rows if x["rh_status"] == "ok"]
        wok = [x for x in rows if x["win_status"] == "ok"]
        lines.append(
            f"  r = {r}: receding ok {len(ok)}/{len(rows)}, max err (ok) "
            f"{max((x['rh_err'] for x in ok), default=float('nan')):.1e}, median time "
            f"{np.median([x['rh_time_s'] for x in rows]):.2f} s | window ok {len(wok)}/"
            f"{len(rows)}, err (ok) median {np.median([x['win_err'] for x in wok]) if wok else float('nan'):.2f}"
            f" max {max((x['win_err'] for x in wok), default=float('nan')):.2f}, high "
            f"residual {sum(x['win_high_residual'] for x in rows)}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", action="append", help="repeatable; default A, B, C")
    ap.add_argument("--method", default="aimpc")
    ap.add_argument("--backend", default="bnb")
    ap.add_argument("--out", default="results/receding_fit", metavar="DIR")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res, text = [], []
    for name in args.scenario or ["A", "B", "C"]:
        o = study(name, args.method, args.backend)
        res.append(o)
        text.append(report(o))
        print(text[-1], flush=True)
    (out / "receding_fit.txt").write_text("\n".join(text) + "\n")
    (out / "receding_fit.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
