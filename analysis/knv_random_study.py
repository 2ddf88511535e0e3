"""Random closed-loop safety study with K = 2..4 NVs: seeded, resumable, one command.

Scenario i is drawn from ``numpy.random.default_rng([seed, i])`` on scenario A's defaults: K
uniform in 2..4; each NV in the target lane (probability 0.8) or the left lane; speeds uniform
in [5, 20] m/s; NV 1's offset uniform in [-20, 20] m and each further NV of a lane 12 to 36 m
behind the one ahead of it, redrawn until the start is admissible (each can stop behind the one
ahead if that brakes at u_min, ``aimpc_drake.following``); weights on the simplex (Dirichlet);
reference speeds uniform in [10, 20] m/s; the ego's speed uniform in [5, 20] m/s and reference
in [12, 20] m/s; the ramp 80 to 150 m; ``nv_mpc.ellipse_a_m`` 10 to 15 m and ``ego_mpc.gap_m``
2 to 5 m; each NV's driver ``qcqp`` (0.7) or ``idm`` / ``aggressive`` (0.15 each); observation
faults (``obs_noise``, ``obs_drop``, ``obs_hold`` at rate 0.05) in one scenario out of four.
Every scenario is run once per method (aimpc, nonadaptive, cv, ca), backend ``bnb``, for 8 s.

Safety is judged from the dense logs, per target-lane NV, by
:func:`aimpc_drake.safety_measures.safety_checks` (collision, lane-band intrusion, ramp overrun, v < 0),
and NV-NV collisions by the run's ``nv_collision``.  Each run is one JSON line in
``OUT/runs.jsonl`` (a rerun skips the (i, method) pairs already there); ``OUT/table.md`` holds
the counts per method, the merge rates with aiMPC's paired sign test against each baseline
(:func:`aimpc_drake.sweep.report.sign_test`) and the closed-loop MIQP solve times per K.

    python analysis/knv_random_study.py --n 200 --out results/knv_random_study --workers 1
    python analysis/knv_random_study.py --out results/knv_random_study --summary-only

``--entry-periods P`` runs every scenario with ``ego_mpc.entry_periods = P`` (the entry rows of
docs/safety.md section 6 on the plan's first P periods; default: the parameter's default); each
record carries the value it ran with; ``--band-guard on|off`` likewise sets
``ego_mpc.band_guard`` (docs/safety.md section 6, "The band guard").
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from random_study import done_runs, safety_counts  # noqa: E402  (shared by the studies)

METHODS = ("aimpc", "nonadaptive", "cv", "ca")
STEP_TIME_LIMIT_S = 30.0  # [s] per MIQP step: the study measures the ladder, not the load
FAULT_RATE = 0.05


def draw(seed: int, i: int) -> dict:
    """Scenario i as a scenario mapping (deterministic in (seed, i))."""
    from aimpc_drake.following import admissible_start
    from aimpc_drake.params import NvMpcParams, VehicleParams

    rng = np.random.default_rng([seed, i])
    veh, nvp = VehicleParams(), NvMpcParams()
    spacing = veh.length_m + nvp.follow_gap_m
    k = int(rng.integers(2, 5))
    nvs, last = [], {}
    for j in range(k):
        lane = 1 if rng.uniform() < 0.8 else 2
        v = round(float(rng.uniform(5, 20)), 2)
        if lane in last:
            s_ahead, v_ahead = last[lane]
            for _ in range(200):
                gap = float(rng.uniform(12, 36))
                if admissible_start(gap, v, v_ahead, veh, nvp.dt_s, spacing):
                    break
                v = round(float(rng.uniform(5, 20)), 2)
            off = round(s_ahead - gap, 2)
        else:
            off = round(float(rng.uniform(-20, 20)), 2)
        q = np.round(rng.dirichlet(np.ones(3)), 4)
        q[np.argmax(q)] += round(1.0 - float(q.sum()), 4)
        r = rng.uniform()
        model = "qcqp" if r < 0.7 else ("idm" if r < 0.85 else "aggressive")
        nvs.append({"lane": lane, "offset_m": off, "v0_m_s": v, "q": [float(x) for x in q],
                    "v_ref_m_s": round(float(rng.uniform(10, 20)), 2), "model": model})
        last[lane] = (off, v)
    data = {"name": f"knv{i}", "road": {"ramp_end_m": round(float(rng.uniform(80, 150)), 1)},
            "ego_mpc": {"gap_m": round(float(rng.uniform(2, 5)), 2),
                        "v_ref_m_s": round(float(rng.uniform(12, 20)), 2)},
            "nv_mpc": {"ellipse_a_m": round(float(rng.uniform(10, 15)), 2)},
            "initial": {"ego_v0_m_s": round(float(rng.uniform(5, 20)), 2)}, "nvs": nvs}
    if rng.uniform() < 0.25:
        data["faults"] = {kind: {"rate": FAULT_RATE, "seed": int(rng.integers(1 << 30))}
                          for kind in ("obs_noise", "obs_drop", "obs_hold")}
    return data


def run_one(job: tuple[int, int, str]) -> dict:
    """One closed loop; its record (an exception is recorded, never raised)."""
    seed, i, method = job[:3]
    ego_mpc = job[3] if len(job) > 3 else {}
    from aimpc_drake.safety_measures import safety_checks
    from aimpc_drake.params import scenario_from_dict
    from aimpc_drake.simulate import run_closed_loop

    data = draw(seed, i)
    data["ego_mpc"].update(ego_mpc)
    rec = {"seed": seed, "i": i, "method": method, "k": len(data["nvs"]),
           "models": [n["model"] for n in data["nvs"]], "faults": "faults" in data}
    t0 = time.perf_counter()
    try:
        sc = scenario_from_dict(data)
        if method == "oracle" and set(sc.nv_models()) != {"qcqp"}:
            raise ValueError("oracle needs QCQP NVs")
        r = run_closed_loop(sc, method, backend="bnb", hindrance=False,
                            time_limit_s=STEP_TIME_LIMIT_S)
    except Exception as exc:  # noqa: BLE001 - a study records, it does not stop
        rec.update(error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)
        return rec
    checks = [safety_checks(sc, r.t, r.ego, r.nv[j], r.command[:, 0])
              for j, n in enumerate(sc.nvs) if n.lane == sc.road.nv_lane]
    first = checks[0] if checks else safety_checks(sc, r.t, r.ego, r.nv[0], r.command[:, 0])
    m = r.metrics
    times = [1e3 * s.solve_time_s for s in r.steps if s.backend != "none"]
    rec.update(entry_periods=sc.ego_mpc.entry_periods, band_guard=sc.ego_mpc.band_guard,
               merged=m.merged, merge_time_s=m.merge_time_s, nv_collision=bool(m.nv_collision),
               collision=any(c["collision"] for c in checks),
               lane_band_intrusion=any(c["lane_band_intrusion"] for c in checks),
               ramp_overrun=first["ramp_overrun"], reversed=first["reversed"],
               statuses=r.status_counts(), solve_ms=[round(t, 3) for t in times],
               wall_s=round(time.perf_counter() - t0, 3))
    return rec


def table(path: Path) -> str:
    from aimpc_drake.sweep.report import sign_test

    recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    by_i: dict[int, dict[str, dict]] = {}
    for r in recs:
        by_i.setdefault(r["i"], {})[r["method"]] = r
    common = sorted(i for i, ms in by_i.items() if set(METHODS) <= set(ms)
                    and not any("error" in ms[m] for m in METHODS))
    lines = [f"{len(common)} scenarios x {len(METHODS)} methods "
             f"(K = 2/3/4: {sum(by_i[i]['aimpc']['k'] == 2 for i in common)}/"
             f"{sum(by_i[i]['aimpc']['k'] == 3 for i in common)}/"
             f"{sum(by_i[i]['aimpc']['k'] == 4 for i in common)}; with observation faults: "
             f"{sum(by_i[i]['aimpc']['faults'] for i in common)}; with an IDM or aggressive NV: "
             f"{sum(set(by_i[i]['aimpc']['models']) != {'qcqp'} for i in common)}; "
             f"errors: {sum('error' in r for r in recs)} runs)", "",
             "| method | merged | NV-NV collisions | ego collisions | off the ramp end "
             "| lane-band intrusions | v < 0 | runs with a safe stop "
             "| aiMPC merged / other merged (sign test p) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for m in METHODS:
        rs = [by_i[i][m] for i in common]
        c = safety_counts(rs)
        merged = c["merged"]
        stops = sum("fallback_safe_stop" in r["statuses"] for r in rs)
        if m == "aimpc":
            pair = "–"
        else:
            w = sum(by_i[i]["aimpc"]["merged"] and not by_i[i][m]["merged"] for i in common)
            lo = sum(by_i[i][m]["merged"] and not by_i[i]["aimpc"]["merged"] for i in common)
            p = sign_test(w, lo)
            pair = f"{w} / {lo} (p = {'–' if p is None else f'{p:.3g}'})"
        n = max(len(rs), 1)
        lines.append(f"| {m} | {merged} ({100 * merged / n:.1f} %) "
                     f"| {c['nv_collisions']} | {c['collisions']} | {c['ramp_overruns']} "
                     f"| {c['lane_band_intrusions']} | {c['reversed']} | {stops} | {pair} |")
    lines += ["", "Closed-loop MIQP solve time per step [ms] (every solved step of every run):",
              "", "| method | K | steps | median | p99 | max |", "|---|---|---|---|---|---|"]
    for m in METHODS:
        for k in (2, 3, 4):
            t = [x for i in common if by_i[i][m]["k"] == k for x in by_i[i][m]["solve_ms"]]
            if t:
                lines.append(f"| {m} | {k} | {len(t)} | {np.median(t):.1f} "
                             f"| {np.percentile(t, 99):.1f} | {max(t):.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=2000, help="number of scenarios (default 2000)")
    p.add_argument("--seed", type=int, default=20261224)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--quick", action="store_true", help="8 scenarios")
    p.add_argument("--summary-only", action="store_true")
    p.add_argument("--entry-periods", type=int, default=None,
                   help="ego_mpc.entry_periods of every run (default: the parameter's default)")
    p.add_argument("--band-guard", choices=("on", "off"), default=None,
                   help="ego_mpc.band_guard of every run (default: the parameter's default)")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / "runs.jsonl"
    n = 8 if a.quick else a.n
    if not a.summary_only:
        done = done_runs(path)
        over = {} if a.entry_periods is None else {"entry_periods": a.entry_periods}
        if a.band_guard is not None:
            over["band_guard"] = a.band_guard == "on"
        jobs = [(a.seed, i, m, over) for i in range(n) for m in METHODS if (i, m) not in done]
        print(f"{len(done)} runs done, {len(jobs)} to go", file=sys.stderr)
        from aimpc_drake.sweep.engine import map_loops
        results = map_loops(run_one, jobs, a.workers)
        t0 = time.perf_counter()
        with open(path, "a") as fh:
            for j, rec in enumerate(results):
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                if j % 20 == 0:
                    print(f"{j}/{len(jobs)} {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if not path.exists():
        p.error(f"{path}: no runs yet")
    t = table(path)
    (a.out / "table.md").write_text(t)
    print(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
