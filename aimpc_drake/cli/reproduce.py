"""Reproduce the paper's simulation studies A, B and C (Tables "Simulation A/B/C conditions").

One parameter set for all studies (the defaults in ``aimpc_drake.params`` and the scenario files);
no study is special-cased.  Each row is one closed-loop run; the paper's stated result is printed
beside ours.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import matplotlib.pyplot as plt

from ..params import load_scenario
from ..simulate import RunResult, run_closed_loop
from ..solvers import BACKENDS
from ..viz.plotting import EGO_COLOR, plot_run
from ..viz.progress import progress_bar
from ._common import (c_stdout_to_stderr, check_backend, check_time_limit, finite_float,
                      fixed2, jsonable, prepare_out_dir)

NATURE = {"A": "Aggressive", "B": "Conservative", "C": "Moderate"}
METHOD_LABEL = {"cv": "Constant velocity non-interactive",
                "ca": "Constant acceleration non-interactive",
                "nonadaptive": "Non-adaptive", "aimpc": "aiMPC"}
# The paper's rows (study, method); the paper's result text comes from the scenario files.
STUDIES = {"A": ("cv", "ca", "aimpc"), "B": ("nonadaptive", "aimpc"),
           "C": ("nonadaptive", "aimpc")}


def _outcome(run: RunResult) -> str:
    m = run.metrics
    if m.collision:
        return "COLLISION"
    return f"Ego merges {m.merge_position}" if m.merged else "Ego unable to merge"


def run_studies(backend: str = "auto", time_limit_s: float | None = 5.0,
                studies=("A", "B", "C"), progress=None) -> dict:
    """Run every row; return ``{"tables": [...], "runs": {(study, method): RunResult}, ...}``.
    ``progress``: called with ``(study, method)`` after each row."""
    runs: dict[tuple[str, str], RunResult] = {}
    tables = []
    t0 = time.perf_counter()
    for study in studies:
        sc = load_scenario(study)
        for method in STUDIES[study]:
            run = run_closed_loop(sc, method, backend=backend, time_limit_s=time_limit_s)
            runs[(study, method)] = run
            if progress is not None:
                progress(study, method)
            m, nv = run.metrics, sc.nvs[0]   # the paper's studies have one NV
            alpha_final = [float(a) for a in run.alpha[0, -1]] if len(run.alpha) else None
            tables.append({
                "study": study, "nature": NATURE[study],
                "q": list(nv.q),
                "v0_ego": sc.initial.ego_v0_m_s, "v0_nv": nv.v0_m_s,
                "method": method, "merged": m.merged, "merge_position": m.merge_position,
                "merge_time_s": m.merge_time_s, "collision": m.collision,
                "nv_hindrance_m": None if m.nv_hindrance_m is None else m.nv_hindrance_m[0],
                "nv_cost_increase": (None if m.nv_cost_increase is None
                                     else m.nv_cost_increase[0]),
                "ego_rms_jerk": m.ego_rms_jerk,
                "ego_max_jerk": m.ego_max_jerk, "alpha_final": alpha_final,
                "result": _outcome(run),
                "paper_result": sc.paper_result.get(method, ""),
                "backend": ",".join(run.backends_used),
                "solver_status_counts": run.status_counts(),
            })
    out = {"tables": tables, "runs": runs, "wall_time_s": time.perf_counter() - t0}
    out["comparisons"] = comparisons(tables)
    return out


def comparisons(tables: list[dict]) -> dict:
    """The paper's quantitative claims, evaluated on our rows."""
    row = {(r["study"], r["method"]): r for r in tables}
    out = {}
    a = row.get(("A", "aimpc"))
    for base in ("cv", "ca"):
        b = row.get(("A", base))
        if a and b and b["nv_hindrance_m"] is not None and a["nv_hindrance_m"] is not None:
            hb, ha = b["nv_hindrance_m"], a["nv_hindrance_m"]
            out[f"A_hindrance_reduction_vs_{base}_pct"] = (
                100.0 * (hb - ha) / hb if hb > 1e-6 else None)
        if a and b and b.get("nv_cost_increase") is not None \
                and a.get("nv_cost_increase") is not None:
            cb, ca = b["nv_cost_increase"], a["nv_cost_increase"]
            # Not the paper's measure: the NV's own cost increase (see metrics.py).
            out[f"A_nv_cost_increase_reduction_vs_{base}_pct"] = (
                100.0 * (cb - ca) / cb if cb > 1e-9 else None)
    b_na, b_ai = row.get(("B", "nonadaptive")), row.get(("B", "aimpc"))
    if b_na and b_ai:
        out["B_rms_jerk_nonadaptive"] = b_na["ego_rms_jerk"]
        out["B_rms_jerk_aimpc"] = b_ai["ego_rms_jerk"]
        out["B_max_jerk_nonadaptive"] = b_na["ego_max_jerk"]
        out["B_max_jerk_aimpc"] = b_ai["ego_max_jerk"]
    return out


def format_tables(tables: list[dict], comparisons_: dict) -> str:
    lines = []
    for study in sorted({r["study"] for r in tables}):
        rows = [r for r in tables if r["study"] == study]
        lines.append(f"Simulation {study} conditions")
        hdr = (f"{'NV nature':<13}{'(q_s, q_v, q_a)':<17}{'v0 ego':>7}{'v0 NV':>7}  "
               f"{'Method':<38}{'Paper':<42}{'Ours':<22}{'hindr. [m]':>11}{'NV dJ':>8}"
               f"{'RMS jerk':>9}{'optimal':>9}  alpha_final")
        lines.append(hdr)
        lines.append("-" * len(hdr))
        for r in rows:
            q = "(" + ", ".join(f"{x:g}" for x in r["q"]) + ")"
            al = ("-" if r["alpha_final"] is None else
                  "(" + ", ".join(f"{x:.2f}" for x in r["alpha_final"]) + ")")
            h = "n/a" if r["nv_hindrance_m"] is None else fixed2(r["nv_hindrance_m"])
            dj = r.get("nv_cost_increase")
            dj = "n/a" if dj is None else fixed2(dj)
            sc = r.get("solver_status_counts") or {}
            opt = f"{sc.get('optimal', 0)}/{sum(sc.values())}"
            lines.append(f"{r['nature']:<13}{q:<17}{r['v0_ego']:>7g}{r['v0_nv']:>7g}  "
                         f"{METHOD_LABEL[r['method']]:<38}{r['paper_result']:<42}"
                         f"{r['result']:<22}{h:>11}{dj:>8}{r['ego_rms_jerk']:>9.2f}{opt:>9}  {al}")
        lines.append("")
    lines.append("optimal: steps whose MIQP was solved to a proven optimum, of all steps; the rest "
                 "used the fallback ladder (solver_status_counts in --json)")
    lines.append("NV dJ: the NV's own stage cost (true weights) in the run minus undisturbed; "
                 "not the paper's measure (aimpc_drake/metrics.py)")
    for k, v in comparisons_.items():
        if v is None and k.startswith("A_hindrance_reduction"):
            lines.append(f"{k}: n/a (the baseline's hindrance is <= 0: nothing to reduce)")
        else:
            lines.append(f"{k}: {'n/a' if v is None else f'{v:.2f}'}")
    return "\n".join(lines)


def make_figures(result: dict, out_dir: str | Path) -> list[Path]:
    """One figure per paper figure: each method's merge, imputation histories, B's motion."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    runs = result["runs"]
    for (study, method), run in runs.items():
        paths += plot_run(run, out, stem=f"study{study}_{method}")
    # Imputation histories with the true weights dashed.
    for study in sorted({s for s, _ in runs}):
        run = runs.get((study, "aimpc"))
        if run is None or not len(run.alpha):
            continue
        fig, ax = plt.subplots(figsize=(6, 3.2))
        q = run.scenario.nvs[0].q
        for i, (name, c) in enumerate(zip(("alpha_s", "alpha_v", "alpha_a"),
                                          ("tab:green", "tab:orange", "tab:purple"))):
            ax.step(run.alpha_t, run.alpha[0, :, i], where="post", color=c, label=name)
        for i, (name, c) in enumerate(zip(("alpha_s", "alpha_v", "alpha_a"),
                                          ("tab:green", "tab:orange", "tab:purple"))):
            # Dashes offset per weight, so true weights that coincide (C: 0.5, 0.5) show both
            # colours alternating instead of the last one drawn.
            ax.axhline(q[i], color=c, lw=1.4, linestyle=(4 * i, (4, 8)),
                       label=f"true {name} = {q[i]:.2f}")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("imputed weight")
        ax.set_title(f"Study {study}: online imputation (true weights dashed)", fontsize=9)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        p = out / f"study{study}_imputation.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    # Study B: motion comparison (speed and jerk), non-adaptive vs aiMPC.
    na, ai = runs.get(("B", "nonadaptive")), runs.get(("B", "aimpc"))
    if na is not None and ai is not None:
        fig, axes = plt.subplots(2, 1, figsize=(6, 4.5), sharex=True)
        for run, ls, label in ((na, "--", "non-adaptive"), (ai, "-", "aiMPC")):
            jerk = (run.command[:, 0] - run.ego[:, 2]) / run.scenario.vehicle.tau_s
            axes[0].plot(run.t, run.ego[:, 1], ls, color=EGO_COLOR, label=label)
            axes[1].plot(run.t, jerk, ls, color=EGO_COLOR, label=label)
        axes[0].axhline(na.scenario.ego_mpc.v_ref_m_s, color="k", lw=0.8, ls=":",
                        label="v_ref")
        axes[0].set_ylabel("ego speed [m/s]")
        axes[1].set_ylabel("ego jerk [m/s³]")
        axes[1].set_xlabel("t [s]")
        axes[0].legend(fontsize=7)
        axes[0].set_title("Study B: ego motion, non-adaptive vs aiMPC", fontsize=9)
        fig.tight_layout()
        p = out / "studyB_motion_comparison.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def to_json(result: dict) -> dict:
    return {"tables": result["tables"], "comparisons": result["comparisons"],
            "wall_time_s": result["wall_time_s"],
            "figures": [str(p) for p in result.get("figures", [])]}


def add_parser(sub) -> None:
    r = sub.add_parser("reproduce", help="run the paper's studies A, B, C and print the tables")
    r.add_argument("--out", metavar="DIR", help="write the figures here")
    r.add_argument("--backend", default="auto", choices=("auto", *BACKENDS))
    r.add_argument("--time-limit", type=finite_float, default=5.0, metavar="S",
                   help="per-step MIQP time limit (default 5 s)")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args) -> int:
    check_backend(args.backend)
    check_time_limit(args.time_limit)
    prepare_out_dir(args.out)
    n_rows = sum(len(m) for m in STUDIES.values())
    with c_stdout_to_stderr(), progress_bar(n_rows, "reproduce", args.json, unit="rows") as bar:
        result = run_studies(backend=args.backend, time_limit_s=args.time_limit,
                             progress=lambda study, method: (
                                 bar.set_postfix_str(f"{study} {method}"), bar.update(1)))
        if args.out:
            result["figures"] = make_figures(result, args.out)
    if args.json:
        print(json.dumps(jsonable(to_json(result))))
    else:
        print(format_tables(result["tables"], result["comparisons"]))
        print(f"\nwall time {result['wall_time_s']:.1f} s")
        if args.out:
            print(f"figures in {args.out}")
    return 0
