"""The contingency method on the random study's hard cases, and its closed-loop solve times.

``gap``: the scenarios of ``results/merge_rate_gap/rows.jsonl`` where the constant-velocity
baseline merges within the scenario's 8 s and aiMPC does not (``kind: baseline only``), each
run with ``contingency`` for 8 s as in the random study (scenario A with the row's speeds,
offset and NV weights, backend bnb, the study's per-step limit); merged within 8 s, where, and
the dense-log safety checks (``safety_measures.safety_checks``: collision, ramp overrun,
lane-band intrusion, reversing).

``times``: per-step bnb solve times in closed loop, interleaved per scenario: ``contingency``
and ``aimpc`` on the same scenario one after the other (so the load is shared), on K = 1
(A, B, C, hil and the gap cases) and K = 2 (gap, two_lanes) scenarios; median, p95, max and
the ratio of medians.

``gurobipy``: the steps of contingency closed loops at N = 6 (A, B, C; gurobipy's size-limited
licence refuses the N = 15 program even condensed), each solved by bnb and by gurobipy (full
form), twice, interleaved: status and cost agreement and the ratio of median times.

    nice -n 10 python analysis/contingency_study.py --out results/contingency
    nice -n 10 python analysis/contingency_study.py --part gurobipy --out results/contingency
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import aimpc_drake  # noqa: F401  (first: one BLAS thread, as the package sets it, before numpy)
import numpy as np

STEP_TIME_LIMIT_S = 30.0  # as analysis/random_study.py: measure the method, not the load


def _scenario(rec: dict, duration: float = 8.0):
    from aimpc_drake.params import load_scenario
    return load_scenario("A").replace(
        initial={"ego_v0_m_s": rec["ego_speed"], "nv_v0_m_s": rec["nv_speed"],
                 "nv_offset_m": rec["nv_offset"]},
        nv_mpc={"q": tuple(rec["nv_weights"])}, sim={"duration_s": duration})


def run(sc, method: str) -> dict:
    from aimpc_drake.safety_measures import safety_checks
    from aimpc_drake.simulate import run_closed_loop
    r = run_closed_loop(sc, method, backend="bnb", hindrance=False,
                        time_limit_s=STEP_TIME_LIMIT_S)
    m = r.metrics
    out = {"method": method, "merged": m.merged, "merge_position": m.merge_position,
           "merge_time_s": m.merge_time_s, "statuses": r.status_counts(),
           "solve_ms": [round(s.solve_time_s * 1e3, 3) for s in r.steps],
           "rms_jerk": m.ego_rms_jerk}
    if sc.n_nv == 1:
        out.update(safety_checks(sc, r.t, r.ego, r.nv[0], r.command[:, 0]))
    out["collision"] = bool(out.get("collision", False) or m.collision)
    return out


def _stats(ms) -> dict:
    a = np.asarray(ms, float)
    return {"n": int(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max())}


def gurobipy_part(out: Path, names) -> list[str]:
    from aimpc_drake.formulations.contingency import ContingencyMiqp
    from aimpc_drake.params import load_scenario
    from aimpc_drake.simulate import run_closed_loop
    from aimpc_drake.solvers import solve
    from aimpc_drake.solvers.contingency_bnb import StructuredContingencyBnb
    lines = ["| scenario (N = 6) | solves | status and cost agree | bnb median [ms] | gurobipy "
             "median [ms] | ratio |", "|---|---|---|---|---|---|"]
    rows = {}
    for name in names:
        sc = load_scenario(name).replace(ego_mpc={"N": 6})
        r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False)
        ins = [s.miqp_update.inputs() for s in r.steps if s.miqp_update is not None]
        cm = ContingencyMiqp.from_scenario(sc)
        bb = StructuredContingencyBnb(cm)
        tb, tg, agree = [], [], 0
        for _ in range(2):
            for i in ins:
                cu = cm.update(**i)
                t = time.perf_counter()
                r1 = solve(cm.prog, backend="bnb", structured=bb.bound(cu))
                tb.append(time.perf_counter() - t)
                t = time.perf_counter()
                r2 = solve(cm.prog, backend="gurobipy")
                tg.append(time.perf_counter() - t)
                agree += r1.status == r2.status and (not r2.is_success() or abs(
                    r1.get_optimal_cost() - r2.get_optimal_cost())
                    <= 1e-5 * max(1.0, abs(r2.get_optimal_cost())))
        mb, mg = float(np.median(tb)) * 1e3, float(np.median(tg)) * 1e3
        rows[name] = {"solves": len(tb), "agree": agree, "bnb_ms": mb, "gurobipy_ms": mg}
        lines.append(f"| {name} | {len(tb)} | {agree} | {mb:.1f} | {mg:.1f} | {mg / mb:.1f} |")
    (out / "gurobipy.json").write_text(json.dumps(rows, indent=1))
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rows", type=Path, default=Path("results/merge_rate_gap/rows.jsonl"))
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--quick", action="store_true", help="5 gap cases, scenarios A and gap")
    p.add_argument("--part", choices=("gap", "times", "both", "gurobipy"), default="both")
    a = p.parse_args(argv)
    from aimpc_drake.params import load_scenario
    a.out.mkdir(parents=True, exist_ok=True)
    rows = [json.loads(x) for x in a.rows.read_text().splitlines() if x.strip()]
    rows = [r for r in rows if r["kind"] == "baseline only"]
    if a.quick:
        rows = rows[:5]
    lines = []
    if a.part in ("gap", "both"):
        out = []
        for r in rows:
            res = run(_scenario(r), "contingency")
            res["i"] = r["i"]
            out.append(res)
            print(json.dumps({k: res[k] for k in ("i", "merged", "merge_time_s")}),
                  file=sys.stderr)
        (a.out / "gap_rows.jsonl").write_text("".join(json.dumps(x) + "\n" for x in out))
        merged8 = [x for x in out if x["merged"] and x["merge_time_s"] <= 8.0]
        unsafe = {k: sum(bool(x.get(k)) for x in out)
                  for k in ("collision", "ramp_overrun", "lane_band_intrusion", "reversed")}
        steps = sum(sum(x["statuses"].values()) for x in out)
        proven = sum(x["statuses"].get("optimal", 0) for x in out)
        lines += [f"gap cases (cv merges within 8 s, aimpc does not): {len(out)}; contingency "
                  f"merges within 8 s in {len(merged8)} "
                  f"(ahead {sum(x['merge_position'] == 'ahead' for x in merged8)}, behind "
                  f"{sum(x['merge_position'] == 'behind' for x in merged8)}); "
                  + ", ".join(f"{k} {v}" for k, v in unsafe.items())
                  + f"; steps proven optimal {proven} of {steps}",
                  f"gap cases' solve times [ms]: "
                  f"{_stats([t for x in out for t in x['solve_ms']])}"]
    if a.part in ("times", "both"):
        names = ("A", "gap") if a.quick else ("A", "B", "C", "hil", "gap", "two_lanes")
        table = {}
        for name in names:
            sc = load_scenario(name)
            t0 = time.perf_counter()
            c, b = run(sc, "contingency"), run(sc, "aimpc")
            table[name] = {"K": sc.n_nv, "contingency": _stats(c["solve_ms"]),
                           "aimpc": _stats(b["solve_ms"]),
                           "statuses": c["statuses"], "wall_s": time.perf_counter() - t0}
        (a.out / "times.json").write_text(json.dumps(table, indent=1))
        lines += ["", "| scenario | K | contingency median / p95 / max [ms] | aimpc median / p95 "
                  "/ max [ms] | ratio of medians | contingency steps |",
                  "|---|---|---|---|---|---|"]
        for name, t in table.items():
            c, b = t["contingency"], t["aimpc"]
            lines.append(f"| {name} | {t['K']} | {c['median']:.1f} / {c['p95']:.1f} / "
                         f"{c['max']:.1f} | {b['median']:.1f} / {b['p95']:.1f} / {b['max']:.1f} "
                         f"| {c['median'] / b['median']:.1f} | {t['statuses']} |")
    if a.part == "gurobipy":
        lines += gurobipy_part(a.out, ("A",) if a.quick else ("A", "B", "C"))
        (a.out / "gurobipy.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
        return 0
    (a.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
