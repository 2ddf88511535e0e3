"""Which model of people?  The candidates the benchmark's people model was chosen from.

On the authors' logs (``aimpc humans``, docs/humans.md), at the benchmark's prediction origins,
each candidate NV model predicts the human NV's position at +1.2, +2.4, +4.8 s; the table gives
the pooled median / p90 error and the by-run wins and losses against constant velocity.  The
candidates vary what the NV's MPC is told the person wants (its reference speed) and how its
weights are found:

* ``own_speed_w{w}``: weights (0, w, 1 - w), v_ref = the NV's speed at the origin, 5 m keep-out;
* ``own_speed_12m``: the same (w = 0.5) with the paper's 12 m keep-out;
* ``max_speed``, ``mid_speed``, ``trend_speed``: v_ref = the highest speed of the run so far, the
  midpoint of that and the current speed, or the current speed plus its change over 1.2 s;
* ``window_fit``, ``receding_fit``: v_ref = own speed, weights imputed by the window / receding
  fit on the last 1.2 s (kept when a fit fails);
* ``backtest``: (w, v_ref - v) from a 5 x 6 grid, the pair whose roll-out from 1.2 s ago best
  reproduced the last 1.2 s.

    python analysis/humans_people_model.py --logs ../shared/data/hil --stride 4 --out DIR
    python analysis/humans_people_model.py --logs ../shared/data/hil --quick --out DIR

``--stride N`` takes every N-th run of expt1-expt4 (the choice was made with N = 4); ``--quick``
the first two runs of each experiment.  Writes ``people_model.json`` and ``people_model.md``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from aimpc_drake.formulations.imputation import impute_receding, impute_weights
from aimpc_drake.humans.benchmark import origin_ticks, rollout_mpc
from aimpc_drake.humans.hil_log import TICK_S, find_logs, read_log
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import HumansParams, NvMpcParams, VehicleParams

CANDIDATES = ("cv", "own_speed_w0.3", "own_speed_w0.5", "own_speed_w0.7", "own_speed_w0.9",
              "own_speed_12m", "max_speed", "mid_speed", "trend_speed", "window_fit",
              "receding_fit", "backtest")


def run_candidates(log, hp: HumansParams, veh: VehicleParams) -> dict[str, np.ndarray]:
    dt, T = hp.dt_s, NvMpcParams().T
    dm = DiscreteModels.build(veh, dt)
    ko5 = (hp.human_keepout_m, NvMpcParams().ellipse_b_lanes)
    ko12 = (NvMpcParams().ellipse_a_m, NvMpcParams().ellipse_b_lanes)
    ticks, step = origin_ticks(log, hp)
    hs = [int(round(h / dt)) for h in hp.horizons_s]
    ht = [int(round(h / TICK_S)) for h in hp.horizons_s]
    n = max(hs)
    err = {c: np.full((ticks.size, len(hs)), np.nan) for c in CANDIDATES}
    kept = {"window_fit": np.array(hp.people_q), "receding_fit": np.array(hp.people_q)}
    for i, k in enumerate(ticks):
        x0, t0 = log.nv[k], float(log.t[k])
        truth = np.array([log.nv[k + h, 0] for h in ht])
        ego = log.ego[k + step * np.arange(n)]

        def mpc(w, v_ref, ko=ko5, q=None):
            q = np.array([0.0, w, 1.0 - w]) if q is None else q
            xs = rollout_mpc(x0, t0, q, n, ego, v_ref, float(x0[0] - v_ref * t0), veh, dt, T,
                             ko, dm)
            return xs[hs, 0] - truth

        v = float(max(0.0, x0[1]))
        err["cv"][i] = x0[0] + x0[1] * np.asarray(hp.horizons_s) - truth
        for w in (0.3, 0.5, 0.7, 0.9):
            err[f"own_speed_w{w:g}"][i] = mpc(w, v)
        err["own_speed_12m"][i] = mpc(0.5, v, ko12)
        vmax = float(np.max(log.nv[:k + 1, 1]))
        err["max_speed"][i] = mpc(0.5, vmax)
        err["mid_speed"][i] = mpc(0.5, 0.5 * (v + vmax))
        err["trend_speed"][i] = mpc(0.5, max(0.0, 2 * v - float(log.nv[max(0, k - 3 * step), 1])))
        idx = k - step * np.arange(hp.window, -1, -1)
        X, t, E = log.nv[idx], log.t[idx], log.ego[idx]
        s_ref0 = float(X[0, 0] - v * t[0])
        res = impute_weights(X, t, veh, dt, v, s_ref0, E, keepout=ko5)
        if res.status == "ok":
            kept["window_fit"] = res.alpha
        err["window_fit"][i] = mpc(0, v, q=kept["window_fit"])
        rh = impute_receding(X, t, veh, dt, v, s_ref0, E, T=T, keepout=ko5,
                             grid=hp.receding_grid)
        if rh.status == "ok":
            kept["receding_fit"] = rh.alpha
        err["receding_fit"][i] = mpc(0, v, q=kept["receding_fit"])
        kb = k - step * hp.window
        xb, tb = log.nv[kb], float(log.t[kb])
        egb = log.ego[kb + step * np.arange(hp.window)]
        obs = log.nv[kb + step * np.arange(1, hp.window + 1), 0]
        best = None
        for w in (0.1, 0.3, 0.5, 0.7, 0.9):
            for dv in (-2.0, -1.0, 0.0, 1.0, 2.0, 3.0):
                vr = max(0.0, float(xb[1]) + dv)
                xs = rollout_mpc(xb, tb, np.array([0, w, 1 - w]), hp.window, egb, vr,
                                 float(xb[0] - vr * tb), veh, dt, T, ko5, dm)
                sse = float(np.sum((xs[1:, 0] - obs) ** 2))
                if best is None or sse < best[0]:
                    best = (sse, w, dv)
        err["backtest"][i] = mpc(best[1], max(0.0, v + best[2]))
    return err


def table(runs: dict, hp: HumansParams) -> tuple[str, dict]:
    hz = [f"{h:g}" for h in hp.horizons_s]
    out = {}
    lines = ["| candidate | " + " | ".join(f"+{h} s median / p90" for h in hz)
             + " | wins-losses vs CV by run (" + ", ".join(f"+{h}" for h in hz) + ") |",
             "|---|" + "---|" * (len(hz) + 1)]
    for c in CANDIDATES:
        E = np.vstack([r[c] for r in runs.values() if r[c].size])
        med = np.nanmedian(np.abs(E), axis=0)
        p90 = np.nanpercentile(np.abs(E), 90, axis=0)
        w, l = np.zeros(len(hz), int), np.zeros(len(hz), int)
        for r in runs.values():
            if not r[c].size:
                continue
            a = np.nanmedian(np.abs(r[c]), axis=0)
            b = np.nanmedian(np.abs(r["cv"]), axis=0)
            w += a < b
            l += a > b
        out[c] = {"median": med.tolist(), "p90": p90.tolist(), "wins_vs_cv": w.tolist(),
                  "losses_vs_cv": l.tolist()}
        lines.append(f"| {c} | " + " | ".join(f"{m:.2f} / {p:.2f}" for m, p in zip(med, p90))
                     + " | " + ", ".join(f"{a}-{b}" for a, b in zip(w, l)) + " |")
    return "\n".join(lines), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--logs", required=True)
    ap.add_argument("--experiments", default="expt1,expt2,expt3,expt4")
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    hp, veh = HumansParams(), VehicleParams()
    found = find_logs(a.logs, a.experiments.split(","))
    files = [(e, f) for e, fs in found.items() for f in (fs[:2] if a.quick else fs)]
    if not a.quick:
        files = files[::a.stride]
    runs = {f"{e}/{f.stem}": run_candidates(read_log(f), hp, veh) for e, f in files}
    text, data = table(runs, hp)
    text = f"{len(runs)} runs of {a.experiments}\n\n" + text
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "people_model.md").write_text(text + "\n")
    (out / "people_model.json").write_text(json.dumps({"runs": list(runs), "table": data},
                                                      indent=1))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
