"""How does aiMPC do against NV drivers it did not model, and how safe are the merges?

The ego's MIQP assumes an NV that is the paper's QCQP MPC with unknown weights.  This script runs
the paper's studies A, B and C against NVs that are not: IDM, the gap-closing "aggressive" IDM,
a replayed recording (non-reactive) and SUMO's Krauss and IDM drivers (co-simulated, if the
``sumo`` extra is installed), with aiMPC, the non-adaptive joint MPC and the CV baseline, at NV
offsets from -10 to +10 m.  For every run it records the outcome, SUMO's collision count, the
surrogate safety measures (``aimpc_drake.safety_measures``), jerk and hindrance, and, for aiMPC,
the weights the estimator imputes and when they settle (the first step after which they stay
within 0.05 of the final estimate in every component).  It also reports the safety measures of
the paper's seven rows (the QCQP NV at offset 0).

The replayed recording is SUMO's Krauss NV (imperfection 0.5) driving the study's initial speed
towards the NV's reference speed with no ego in the network, sampled every 0.1 s (without SUMO:
the IDM driver's undisturbed run).  The CSVs are written next to the results.

    python analysis/unmodelled_drivers.py --out results/unmodelled_drivers
    python analysis/unmodelled_drivers.py --quick --out /tmp/drivers     # offset 0 only

Writes ``runs.json`` (one record per run), ``tables.md`` (the tables of docs/drivers.md) and the replay
CSVs into ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from aimpc_drake.diagram import FAR_EGO, initial_nv_states, nv_driver_system
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.nv_plant import NvPlant

try:
    from aimpc_drake.cosim import run_sumo
    from aimpc_drake.systems.sumo_cosim import SumoCoSim, libsumo_module

    libsumo_module()
    HAVE_SUMO = True
except (ImportError, ValueError):
    HAVE_SUMO = False

PAPER_ROWS = [("A", "cv"), ("A", "ca"), ("A", "aimpc"), ("B", "nonadaptive"), ("B", "aimpc"),
              ("C", "nonadaptive"), ("C", "aimpc")]
METHODS = ("aimpc", "nonadaptive", "cv")
SETTLE_TOL = 0.05


def record_replay(study: str, out: Path, duration_s: float) -> Path:
    """A recorded NV trajectory for ``study`` (see the module docstring) as t,s,v,a."""
    sc = load_scenario(study)
    T = duration_s + 2.0
    builder = DiagramBuilder()
    if HAVE_SUMO:
        nv = builder.AddSystem(SumoCoSim.from_scenario(sc, "krauss", with_ego=False))
        port = nv.GetOutputPort("nv_state")
        source = "sumo-krauss"
    else:
        sc_idm = sc.replace(nv_driver={"model": "idm"})
        x_nv0 = initial_nv_states(sc_idm)[0]
        plant = builder.AddSystem(NvPlant(sc.vehicle, x_nv0))
        drv = builder.AddSystem(nv_driver_system(sc_idm))
        far = builder.AddSystem(ConstantVectorSource(FAR_EGO))
        builder.Connect(far.get_output_port(0), drv.GetInputPort("ego_state"))
        builder.Connect(plant.get_output_port(0), drv.GetInputPort("nv_state"))
        builder.Connect(drv.GetOutputPort("u"), plant.GetInputPort("u"))
        port, nv = plant.get_output_port(0), None
        source = "idm"
    log = LogVectorOutput(port, builder, 0.1)
    sim = Simulator(builder.Build())
    try:
        sim.AdvanceTo(T)
    finally:
        if HAVE_SUMO:
            nv.close()
    lg = log.FindLog(sim.get_context())
    path = out / f"replay_{study}_{source}.csv"
    with open(path, "w") as f:
        f.write("t,s,v,a\n")
        for t, (s, v, a) in zip(lg.sample_times(), lg.data().T):
            f.write(f"{t:.6f},{s:.6f},{v:.6f},{a:.6f}\n")
    return path


def settle_time(alpha_t: np.ndarray, alpha: np.ndarray) -> float | None:
    """First time after which alpha stays within SETTLE_TOL of its final value; None if only
    the last estimate does (not settled within the run)."""
    if len(alpha) < 2:
        return None
    dev = np.max(np.abs(alpha - alpha[-1]), axis=1)
    outside = np.flatnonzero(dev > SETTLE_TOL)
    if outside.size == 0:
        return float(alpha_t[0])
    k = int(outside[-1]) + 1
    return None if k >= len(alpha_t) - 1 else float(alpha_t[k])


def record(run, study: str, driver: str, offset: float, wall_s: float) -> dict:
    js = run.to_json()
    m = run.metrics
    rec = {"study": study, "driver": driver, "method": run.method, "offset_m": offset,
           "outcome": ("collision" if m.collision else m.merge_position if m.merged
                       else "unable"),
           "collision": m.collision, "merged": m.merged, "min_gap_m": m.min_gap_m,
           "nv_hindrance_m": None if m.nv_hindrance_m is None else m.nv_hindrance_m[0],
           "nv_cost_increase": (None if m.nv_cost_increase is None
                                else m.nv_cost_increase[0]),
           "ego_rms_jerk": m.ego_rms_jerk, "ego_max_jerk": m.ego_max_jerk,
           "safety": js["nvs"][0]["safety"],
           "solver_status_counts": js["solver_status_counts"],
           "wall_s": wall_s}
    if "sumo" in js:
        rec["sumo_collisions"] = js["sumo"]["collisions"]
        rec["sumo_ssm"] = js["sumo"]["ssm"]
    if run.method == "aimpc" and len(run.alpha):
        rec["alpha_final"] = [float(x) for x in run.alpha[0][-1]]
        rec["alpha_settle_s"] = settle_time(run.alpha_t, run.alpha[0])
        rec["estimator_status_counts"] = js["nvs"][0]["estimator_status_counts"] or {}
    return rec


def run_one(study, driver, method, offset, backend, replay_csv):
    sc = load_scenario(study).replace(initial={"nv_offset_m": float(offset)})
    t0 = time.perf_counter()
    if driver.startswith("sumo-"):
        run = run_sumo(sc, method, driver[5:], backend=backend)
    else:
        sc = sc.replace(nv_driver={"model": driver, "replay_csv": str(replay_csv or "")})
        run = run_closed_loop(sc, method, backend=backend)
    return record(run, study, driver, float(offset), time.perf_counter() - t0)


def _med(values):
    vals = [v for v in values if v is not None and np.isfinite(v)]
    return None if not vals else float(np.median(vals))


def _fmt(v, f="{:.2f}"):
    return "–" if v is None else f.format(v)


def tables(paper_rows: list[dict], runs: list[dict]) -> str:
    lines = ["### Safety measures of the paper's seven rows (QCQP NV, offset 0)", "",
             "| study | method | outcome | min gap [m] | min THW [s] | min TTC [s] | "
             "max DRAC [m/s²] | PET [s] | ramp margin [m] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in paper_rows:
        s = r["safety"]
        lines.append(f"| {r['study']} | {r['method']} | {r['outcome']} | "
                     f"{_fmt(r['min_gap_m'])} | {_fmt(s['min_time_headway_s'])} | "
                     f"{_fmt(s['min_ttc_s'])} | {_fmt(s['max_drac_m_s2'])} | "
                     f"{_fmt(s['pet_s'])} | {_fmt(s['ramp_margin_m'], '{:.1f}')} |")
    groups = defaultdict(list)
    for r in runs:
        groups[(r["driver"], r["method"])].append(r)
    offsets = sorted({r["offset_m"] for r in runs})
    lines += ["", f"### Against unmodelled drivers: studies A, B, C x {len(offsets)} NV "
              f"offsets ({offsets[0]:g} to {offsets[-1]:g} m) per cell", "",
              "| NV driver | method | merged | collisions (ours / SUMO's) | safe-stop steps | "
              "median min THW [s] | runs with THW < 0.5 s | median max DRAC [m/s²] | "
              "median ramp margin [m] | median RMS jerk [m/s³] | median hindrance [m] |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (driver, method), rs in groups.items():
        n = len(rs)
        sumo = (f" / {sum(r.get('sumo_collisions', 0) > 0 for r in rs)}"
                if driver.startswith("sumo-") else "")
        stops = sum(r["solver_status_counts"].get("fallback_safe_stop", 0) for r in rs)
        thw = [r["safety"]["min_time_headway_s"] for r in rs]
        low = sum(1 for v in thw if v is not None and v < 0.5)
        lines.append(
            f"| {driver} | {method} | {sum(r['merged'] for r in rs)}/{n} | "
            f"{sum(r['collision'] for r in rs)}{sumo} | {stops} | {_fmt(_med(thw))} | {low} | "
            f"{_fmt(_med(r['safety']['max_drac_m_s2'] for r in rs))} | "
            f"{_fmt(_med(r['safety']['ramp_margin_m'] for r in rs), '{:.1f}')} | "
            f"{_fmt(_med(r['ego_rms_jerk'] for r in rs))} | "
            f"{_fmt(_med(r['nv_hindrance_m'] for r in rs))} |")
    # Paired: aiMPC against each baseline on the same (study, driver, offset).
    lines += ["", "### aiMPC against the baselines, paired on the same study, driver and offset",
              "", "| NV driver | baseline | pairs | aiMPC merged where baseline did not / "
              "vice versa | aiMPC lower RMS jerk | aiMPC larger min THW |",
              "|---|---|---|---|---|---|"]
    key = {(r["study"], r["driver"], r["offset_m"], r["method"]): r for r in runs}
    for driver in dict.fromkeys(r["driver"] for r in runs):
        for base in ("nonadaptive", "cv"):
            pairs = [(key[k], key[(k[0], k[1], k[2], base)]) for k in key
                     if k[1] == driver and k[3] == "aimpc" and (k[0], k[1], k[2], base) in key]
            if not pairs:
                continue
            win = sum(a["merged"] and not b["merged"] for a, b in pairs)
            lose = sum(b["merged"] and not a["merged"] for a, b in pairs)
            jerk = sum(a["ego_rms_jerk"] < b["ego_rms_jerk"] - 1e-9 for a, b in pairs)
            both = [(a["safety"]["min_time_headway_s"], b["safety"]["min_time_headway_s"])
                    for a, b in pairs]
            both = [(x, y) for x, y in both if x is not None and y is not None]
            thw = sum(x > y + 1e-9 for x, y in both)
            lines.append(f"| {driver} | {base} | {len(pairs)} | {win} / {lose} | "
                         f"{jerk}/{len(pairs)} | {thw}/{len(both)} |")
    # Imputed weights.
    lines += ["", "### What the estimator imputes (aiMPC runs)", "",
              "| NV driver | study | final alpha (q_s, q_v, q_a), median over offsets | "
              "range of alpha_v | median settling time [s] (runs settled) | steps not identifiable | "
              "steps with a high residual |",
              "|---|---|---|---|---|---|---|"]
    for driver in dict.fromkeys(r["driver"] for r in runs):
        for study in ("A", "B", "C"):
            rs = [r for r in runs if r["driver"] == driver and r["study"] == study
                  and r["method"] == "aimpc" and "alpha_final" in r]
            if not rs:
                continue
            a = np.array([r["alpha_final"] for r in rs])
            med = np.median(a, axis=0)
            settled = [r["alpha_settle_s"] for r in rs if r["alpha_settle_s"] is not None]
            settle = (f"{np.median(settled):.1f} ({len(settled)}/{len(rs)} settled)"
                      if settled else f"not settled (0/{len(rs)})")
            bad = sum(sum(v for k, v in r["estimator_status_counts"].items()
                          if k not in ("UPDATED", "WINDOW_FILLING", "HIGH_RESIDUAL"))
                      for r in rs)
            high = sum(r["estimator_status_counts"].get("HIGH_RESIDUAL", 0) for r in rs)
            lines.append(f"| {driver} | {study} | ({med[0]:.2f}, {med[1]:.2f}, {med[2]:.2f}) | "
                         f"{a[:, 1].min():.2f}-{a[:, 1].max():.2f} | {settle} | "
                         f"{bad} | {high} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/unmodelled_drivers")
    ap.add_argument("--quick", action="store_true", help="offset 0 only")
    ap.add_argument("--backend", default="bnb")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    offsets = [0.0] if args.quick else [-10.0, -5.0, 0.0, 5.0, 10.0]
    drivers = ["qcqp", "idm", "aggressive", "replay"] + (["sumo-krauss", "sumo-idm"]
                                                          if HAVE_SUMO else [])
    t_start = time.perf_counter()
    quiet = io.StringIO()
    with contextlib.redirect_stdout(quiet):
        replay = {s: record_replay(s, out, load_scenario(s).sim.duration_s) for s in "ABC"}
        paper_rows = []
        for study, method in PAPER_ROWS:
            paper_rows.append(run_one(study, "qcqp", method, 0.0, args.backend, None))
        runs = []
        for driver in drivers:
            for study in "ABC":
                for method in METHODS:
                    for off in offsets:
                        runs.append(run_one(study, driver, method, off, args.backend,
                                            replay[study] if driver == "replay" else None))
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip() or None
    result = {"offsets_m": offsets, "drivers": drivers, "have_sumo": HAVE_SUMO,
              "code_commit": commit,
              "replay_csv": {k: str(v) for k, v in replay.items()},
              "paper_rows": paper_rows, "runs": runs,
              "wall_time_s": time.perf_counter() - t_start}
    (out / "runs.json").write_text(json.dumps(result, indent=1))
    text = tables(paper_rows, runs)
    (out / "tables.md").write_text(text)
    print(text)
    print(f"{len(runs) + len(paper_rows)} runs in {result['wall_time_s']:.0f} s; "
          f"results in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
