"""Solver benchmark: every backend on the same sequence of joint-MIQP instances (``aimpc bench``).

The instances are recorded once per scenario: the ``JointMiqp.update`` inputs (time, both states,
applied lane command, NV weights, reference origins) of a closed-loop run with the ``bnb`` backend
and the non-adaptive method.  Those inputs do not depend on the horizon, so the same states are
re-solved for every horizon N and by every backend, each backend warm-started from its own
previous plan shifted one step, as the controller does.

Per (backend, N) the result holds median / p95 / max solve time [ms] (``MiqpResult.solve_time_s``:
the seam's wall time, extraction included), median nodes, the number of proven optima (and of
proven infeasible instances), and the largest cost difference to the best backend on the same
instance.  "Proven" means status ``optimal`` within the time limit with a gap of at most
``REL_GAP`` (1e-6) and a cost within that gap of the best backend's: ``drake-bnb`` stops at
Drake's fixed gap of 1e-2 and proves none.  ``drake-bnb`` runs with a node limit on a subset of the instances (its rows say so);
``gurobipy`` skips a horizon whose condensed model its licence refuses.  A whole aiMPC step
(estimator + MIQP + LeafSystem overhead) is timed from a closed-loop ``aimpc`` run: wall time of
``Simulator.AdvanceTo`` divided by the number of steps, and the per-step solve times.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from ..diagram import build_closed_loop
from ..formulations.joint_miqp import JointMiqp
from ..params import N_MAX, load_scenario
from ..simulate import make_simulator
from ..solvers import BACKENDS, available_backends, solve
from ..solvers.bnb import REL_GAP
from ..solvers.merge_bnb import DEFAULT_QP_ENGINE, StructuredMergeBnb
from ..viz.progress import progress_bar
from ._common import c_stdout_to_stderr, check_time_limit, finite_float, jsonable

DEFAULT_HORIZONS = (10, 15, 20, 30, 45)
DEFAULT_BACKENDS = ("bnb", "gurobipy", "drake-bnb")
DRAKE_BNB_NODE_LIMIT = 1000  # nodes; MixedIntegerBranchAndBound proves nothing at N >= 20 anyway
DRAKE_BNB_INSTANCES = 2      # per scenario: it takes seconds per instance
DRAKE_BNB_MAX_N = 15         # larger horizons take minutes per instance: skipped
TARGETS_N = 15               # the targets are stated at N = 15


def record_instances(scenario_name, steps: int | None = None, method: str = "nonadaptive",
                     time_limit_s: float | None = None) -> list[dict]:
    """The ``JointMiqp.update`` inputs of a closed-loop run with ``bnb`` (``method``), read
    from the ego controller's step records (``StepRecord.miqp_update``).

    ``scenario_name``: a built-in name, a YAML path or a `Scenario`.  ``steps`` limits the run
    to that many controller steps (None: the scenario's duration)."""
    sc = scenario_name if hasattr(scenario_name, "ego_mpc") else load_scenario(scenario_name)
    loop = build_closed_loop(sc, method, "bnb", time_limit_s=time_limit_s)
    sim = make_simulator(loop.diagram, sc)
    sim.Initialize()
    T = sc.sim.duration_s
    if steps is not None:
        T = min(T, (steps - 0.5) * sc.dt_s)
    sim.AdvanceTo(T)
    recorded = []
    for rec in loop.step_records(sim.get_context()):
        if rec.miqp_update is not None:  # the step's MIQP (not the fallback's re-solves)
            inst = rec.miqp_update.inputs()
            del inst["spacing_m"]  # None: the step's own MIQP
            recorded.append(inst)
    return recorded[:steps] if steps is not None else recorded


def _solve_sequence(scenario_name, N, instances, backend, time_limit_s, node_limit):
    """Solve ``instances`` in order with one JointMiqp of horizon N; one dict per instance."""

    sc = load_scenario(scenario_name).replace(ego_mpc={"N": N})
    miqp = JointMiqp.from_scenario(sc, "joint")
    prio = miqp.branch_priority()
    merge_bnb = StructuredMergeBnb(miqp)
    out, prev = [], None
    for inst in instances:
        update = miqp.update(**inst)
        guess = miqp.shifted_guess(prev) if prev is not None else None
        kw = {}
        if backend != "drake-bnb":
            kw = dict(initial_guess=guess, branch_priority=prio)
        res = solve(miqp.prog, backend=backend, time_limit_s=time_limit_s,
                    node_limit=node_limit, structured=merge_bnb.bound(update), **kw)
        prev = miqp.unpack(res.get_x_val(), inst["t0"]) if res.is_success() else None
        out.append(dict(time_ms=1e3 * res.solve_time_s, nodes=int(res.nodes),
                        status=res.status, mip_gap=float(res.mip_gap),
                        cost=float(res.get_optimal_cost()) if res.is_success() else None,
                        detail=res.detail))
    return out


def _proven_optimal(r) -> bool:
    """Proven optimal to ``REL_GAP`` within the time limit (``drake-bnb``'s own stopping gap
    of 1e-2 is not such a proof: its ``mip_gap`` says so)."""
    return r["status"] == "optimal" and r["mip_gap"] <= REL_GAP


def _cost_tol(best: float) -> float:
    """How far above the best cost on an instance a proven optimum may lie: the gap
    ``REL_GAP``, relative as the backends measure it."""
    return REL_GAP * max(1.0, abs(best))


def _row(backend, N, results, note=""):
    t = np.array([r["time_ms"] for r in results], float)
    nodes = np.array([r["nodes"] for r in results], float)
    n_opt = sum(_proven_optimal(r) for r in results)
    n_inf = sum(r["status"] == "infeasible" for r in results)
    return dict(backend=backend, N=N, n_instances=len(results),
                median_ms=float(np.median(t)) if t.size else None,
                p95_ms=float(np.percentile(t, 95)) if t.size else None,
                max_ms=float(t.max()) if t.size else None,
                median_nodes=float(np.median(nodes)) if nodes.size else None,
                n_optimal=int(n_opt), n_infeasible=int(n_inf), n_proven=int(n_opt + n_inf), n_optimal_off=0,
                max_cost_diff=None, note=note)


def aimpc_step_timing(scenario_name: str = "A", N: int = 15, backend: str = "bnb",
                      steps: int | None = None) -> dict:
    """A whole aiMPC step (estimator + MIQP + LeafSystem overhead) from a closed-loop run."""
    sc = load_scenario(scenario_name).replace(ego_mpc={"N": N})
    loop = build_closed_loop(sc, "aimpc", backend)
    sim = make_simulator(loop.diagram, sc)
    sim.Initialize()
    T = sc.sim.duration_s if steps is None else min(sc.sim.duration_s, (steps - 0.5) * sc.dt_s)
    t0 = time.perf_counter()
    sim.AdvanceTo(T)
    wall = time.perf_counter() - t0
    recs = loop.step_records(sim.get_context())
    st = np.array([r.solve_time_s for r in recs if r.backend != "none"], float) * 1e3
    n = len(recs)
    per_step = 1e3 * wall / max(n, 1)
    return dict(scenario=scenario_name, N=N, backend=backend, steps=n,
                wall_s=wall, wall_per_step_ms=per_step,
                real_time_factor=(1e3 * sc.dt_s / per_step) if per_step > 0 else None,
                solve_median_ms=float(np.median(st)) if st.size else None,
                solve_p95_ms=float(np.percentile(st, 95)) if st.size else None,
                solve_max_ms=float(st.max()) if st.size else None,
                step_status=sorted({r.status for r in recs}),
                note="wall time of Simulator.AdvanceTo (plants, NV QCQP controller, "
                     "estimator, ego MIQP, loggers) divided by the number of ego steps")


def benchmark(horizons=DEFAULT_HORIZONS, backends=None, scenarios=("A", "B", "C"),
              steps: int | None = None, time_limit_s: float | None = None,
              drake_bnb_node_limit: int = DRAKE_BNB_NODE_LIMIT,
              drake_bnb_instances: int = DRAKE_BNB_INSTANCES,
              drake_bnb_max_n: int = DRAKE_BNB_MAX_N, aimpc_step: bool = True,
              progress=None) -> dict:
    """Solve the same recorded MIQP instances with every backend and horizon.

    Parameters
    ----------
    horizons : sequence of int
        Horizons N to build the joint MIQP with.
    backends : sequence of str, optional
        Default: those of ``bnb, gurobipy, drake-bnb`` that are available.
    scenarios : sequence of str
        Scenarios whose closed-loop states are the instances.
    steps : int, optional
        Instances per scenario (default: the whole run, 20 steps of 0.4 s).
    time_limit_s : float, optional
        Per-instance time limit passed to every backend (default none: solve to optimality).
    drake_bnb_node_limit, drake_bnb_instances, drake_bnb_max_n
        ``drake-bnb`` runs with this node limit, on the first instances of each scenario, and
        only up to this horizon.
    aimpc_step : bool
        Also time whole aiMPC steps (scenario A, N = 15 if benchmarked, bnb).
    progress : callable, optional
        Called with one line of text per finished (backend, N).

    Returns
    -------
    dict
        ``{"settings", "instances", "table": [row, ...], "aimpc_step", "targets"}``; a row has
        backend, N, n_instances, median_ms, p95_ms, max_ms, median_nodes, n_optimal,
        n_infeasible, n_proven, max_cost_diff, note, and ``times_ms`` per instance.
    """
    avail = available_backends()
    if backends is None:
        backends = [b for b in DEFAULT_BACKENDS if b in avail]
    backends = list(backends)
    for b in backends:
        if b not in avail:
            raise ValueError(f"backend {b!r} is not available here; available: "
                             f"{', '.join(avail)}")
    horizons = [int(n) for n in horizons]
    if not horizons or min(horizons) < 2:
        raise ValueError(f"horizons {horizons}: need integers >= 2")
    instances = {s: record_instances(s, steps) for s in scenarios}
    per: dict = {}  # (backend, N) -> {scenario: [result per instance]}
    table = []
    for N in horizons:
        for b in backends:
            note, node_limit, res = "", None, {}
            if b == "drake-bnb":
                if N > drake_bnb_max_n:
                    table.append(_row(b, N, [], note=f"skipped: N > {drake_bnb_max_n} takes "
                                      "minutes per instance"))
                    continue
                node_limit = drake_bnb_node_limit
                note = (f"node limit {node_limit}, first {drake_bnb_instances} instances "
                        "per scenario; Clarabel QPs; stops at Drake's gap of 1e-2, so proves "
                        "no optimum to 1e-6")
            skipped = False
            for s in scenarios:
                inst = instances[s]
                if b == "drake-bnb":
                    inst = inst[:drake_bnb_instances]
                res[s] = _solve_sequence(s, N, inst, b, time_limit_s, node_limit)
                if b == "gurobipy" and res[s] and "licence refuses" in res[s][0]["detail"]:
                    skipped = True
                    break
            if skipped:
                table.append(_row(b, N, [], note="skipped: the pip licence refuses the "
                                  "condensed model (> 200 variables)"))
                continue
            per[(b, N)] = res
            flat = [r for s in scenarios for r in res[s]]
            row = _row(b, N, flat, note)
            if b == "bnb":
                row["note"] = f"structured exact B&B, {DEFAULT_QP_ENGINE.upper()} node QPs"
            elif b == "gurobipy":
                dets = {r["detail"].split(";")[-1].split("(")[0].strip() for r in flat}
                row["note"] = "; ".join(sorted(dets))
            row["times_ms"] = [r["time_ms"] for r in flat]
            table.append(row)
            if progress is not None:
                progress(_format_row(row))
    # Cost differences to the best backend on each instance; a claimed optimum above the best
    # cost by more than the gap tolerance is not counted as proven.
    for row in table:
        key = (row["backend"], row["N"])
        if key not in per:
            continue
        worst, off = 0.0, 0
        for s, results in per[key].items():
            for i, r in enumerate(results):
                if r["cost"] is None:
                    continue
                others = [per[(b, row["N"])][s][i]["cost"] for b in backends
                          if (b, row["N"]) in per and i < len(per[(b, row["N"])][s])
                          and per[(b, row["N"])][s][i]["cost"] is not None]
                best = min(others)
                worst = max(worst, r["cost"] - best)
                if _proven_optimal(r) and r["cost"] - best > _cost_tol(best):
                    off += 1
        row["max_cost_diff"] = worst
        row["n_optimal_off"] = off
        if off:
            row["n_optimal"] -= off
            row["n_proven"] -= off
            row["note"] += (f"; {off} 'optimal' above the best cost by more than the gap "
                            "tolerance (not counted as proven)")
    out = dict(settings=dict(horizons=horizons, backends=backends, scenarios=list(scenarios),
                             steps=steps, time_limit_s=time_limit_s,
                             drake_bnb_node_limit=drake_bnb_node_limit,
                             drake_bnb_instances=drake_bnb_instances,
                             drake_bnb_max_n=drake_bnb_max_n),
               instances={s: len(v) for s, v in instances.items()}, table=table)
    out["speedups"] = _speedups(per, backends, horizons, scenarios)
    out["aimpc_step"] = None
    if aimpc_step and "bnb" in backends:
        n_step = TARGETS_N if TARGETS_N in horizons else horizons[0]
        out["aimpc_step"] = aimpc_step_timing("A", n_step, "bnb", steps)
    out["targets"] = _targets(out)
    return out


def _speedups(per, backends, horizons, scenarios) -> list[dict]:
    """Median time of another backend over the median time of bnb on the same instances."""
    out = []
    for N in horizons:
        if ("bnb", N) not in per:
            continue
        for b in backends:
            if b == "bnb" or (b, N) not in per:
                continue
            tb, to = [], []
            for s in scenarios:
                other = per[(b, N)][s]
                tb += [r["time_ms"] for r in per[("bnb", N)][s][:len(other)]]
                to += [r["time_ms"] for r in other]
            if tb:
                out.append(dict(backend=b, N=N, n_instances=len(tb),
                                ratio_of_medians=float(np.median(to) / np.median(tb)),
                                note="lower bound on the ratio (node limit)"
                                if b == "drake-bnb" else ""))
    return out


def _targets(out) -> dict:
    rows = {(r["backend"], r["N"]): r for r in out["table"]}
    bnb = rows.get(("bnb", TARGETS_N))
    t: dict = {}
    if bnb is not None and bnb["n_instances"]:
        t["bnb_median_le_20ms"] = bnb["median_ms"] <= 20
        t["bnb_p95_le_60ms"] = bnb["p95_ms"] <= 60
        t["bnb_max_le_150ms"] = bnb["max_ms"] <= 150
        t["bnb_all_proven"] = bnb["n_proven"] == bnb["n_instances"]
    st = out.get("aimpc_step")
    if st is not None and st["N"] == TARGETS_N:
        t["aimpc_step_median_le_30ms"] = st["wall_per_step_ms"] <= 30
    for sp_ in out["speedups"]:
        if sp_["N"] != TARGETS_N:
            continue
        if sp_["backend"] == "drake-bnb":
            t["ge_100x_faster_than_drake_bnb"] = sp_["ratio_of_medians"] >= 100
        elif sp_["backend"] == "gurobipy":
            t["faster_than_gurobipy"] = sp_["ratio_of_medians"] > 1
    return t


def _fmt(v, spec=".1f"):
    return "-" if v is None else format(v, spec)


def _format_row(r) -> str:
    return (f"{r['backend']:<10} {r['N']:>3} {r['n_instances']:>5} {_fmt(r['median_ms']):>9} "
            f"{_fmt(r['p95_ms']):>9} {_fmt(r['max_ms']):>9} {_fmt(r['median_nodes'], '.0f'):>7} "
            f"{r['n_proven']:>4}/{r['n_instances']:<4} {_fmt(r['max_cost_diff'], '.1e'):>8}  "
            f"{r['note']}")


def format_table(result: dict) -> str:
    """The benchmark as a text table."""
    lines = [f"{'backend':<10} {'N':>3} {'inst':>5} {'median':>9} {'p95':>9} {'max':>9} "
             f"{'nodes':>7} {'proven':>9} {'dcost':>8}  note",
             f"{'':<10} {'':>3} {'':>5} {'[ms]':>9} {'[ms]':>9} {'[ms]':>9}"]
    lines += [_format_row(r) for r in result["table"]]
    for s in result["speedups"]:
        lines.append(f"speed-up of bnb over {s['backend']} at N = {s['N']}: "
                     f"{s['ratio_of_medians']:.1f}x (ratio of medians, {s['n_instances']} "
                     f"instances) {s['note']}")
    st = result.get("aimpc_step")
    if st:
        lines.append(f"whole aiMPC step (scenario {st['scenario']}, N = {st['N']}, "
                     f"{st['steps']} steps): {st['wall_per_step_ms']:.1f} ms per step "
                     f"({st['real_time_factor']:.0f}x real time); MIQP median "
                     f"{_fmt(st['solve_median_ms'])}, p95 {_fmt(st['solve_p95_ms'])}, max "
                     f"{_fmt(st['solve_max_ms'])} ms")
    for k, v in result["targets"].items():
        lines.append(f"target {k}: {'met' if v else 'NOT met'}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- CLI
def _int_list(text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected integers like 10,15,20") from None
    if not vals or min(vals) < 2 or max(vals) > N_MAX:
        raise argparse.ArgumentTypeError(f"{text!r}: expected integers in [2, {N_MAX}]")
    return vals


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1")
    return v


def _str_list(text: str) -> tuple[str, ...]:
    vals = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [v for v in vals if v not in BACKENDS]
    if not vals or bad:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed backends {', '.join(BACKENDS)}")
    return vals


def add_parser(subparsers) -> None:
    """Register ``aimpc bench`` on the CLI's subparsers."""
    b = subparsers.add_parser("bench", help="benchmark the MIQP backends on the same instances")
    b.add_argument("--horizons", type=_int_list, default=None, metavar="N1,N2,...",
                   help="horizons (default 10,15,20,30,45; --quick: 10,15)")
    b.add_argument("--backends", type=_str_list, default=None, metavar="B1,B2,...",
                   help="backends (default: available ones of bnb, gurobipy, drake-bnb)")
    b.add_argument("--scenarios", default="A,B,C", metavar="A,B,C")
    b.add_argument("--steps", type=_positive_int, default=None, metavar="K",
                   help="instances per scenario (default: the whole run; --quick: 6)")
    b.add_argument("--time-limit", type=finite_float, default=None, metavar="S",
                   help="per-instance time limit (default none)")
    b.add_argument("--quick", action="store_true", help="small and fast (horizons 10,15)")
    b.add_argument("--json", action="store_true", help="print exactly one JSON object")
    b.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    """Run the benchmark; a table, or one JSON object with ``--json``."""
    horizons = args.horizons or ((10, 15) if args.quick else DEFAULT_HORIZONS)
    steps = args.steps if args.steps is not None else (6 if args.quick else None)
    scenarios = tuple(s.strip() for s in args.scenarios.split(",") if s.strip())
    if not scenarios:
        raise ValueError(f"--scenarios {args.scenarios!r}: allowed a comma-separated list of "
                         f"scenarios, e.g. A,B,C")
    for name in scenarios:
        load_scenario(name)  # ValueError naming the bad one
    check_time_limit(args.time_limit)

    n_rows = len(horizons) * len(args.backends or DEFAULT_BACKENDS)
    with c_stdout_to_stderr(), progress_bar(n_rows, "bench", args.json, unit="rows") as bar:
        def progress(line):  # each finished row: a line above the bar, on a terminal only
            if not bar.disable:
                bar.write(line, file=sys.stderr)
            bar.update(1)

        result = benchmark(horizons=horizons, backends=args.backends, scenarios=scenarios,
                           steps=steps, time_limit_s=args.time_limit, progress=progress)
    if args.json:
        print(json.dumps(jsonable(result)))
    else:
        print(format_table(result))
    return 0
