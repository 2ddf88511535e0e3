"""Exactness and speed of ``bnb`` across the parameter envelope, against gurobipy.

Random parameter sets over documented plausible ranges (below); for each, one closed-loop run
with ``bnb`` (per-step limit ``RUN_LIMIT_S``) records the ``JointMiqp.update`` inputs of every
step, and the same programs are then solved again, in order, by ``bnb`` (limit ``BNB_LIMIT_S``)
and by gurobipy (limit ``GRB_LIMIT_S``; condensed at N = 15, the pip licence), each warm-started
from its own previous plan shifted by one step, as the controller does.  Per instance: both
statuses, costs, solve times (the seam's wall time and the process CPU time), and the load
average.

    python analysis/bnb_envelope.py run --sets 120 --out results/bnb_envelope   # resumable
    python analysis/bnb_envelope.py summary --out results/bnb_envelope          # table, JSON

``run`` appends one JSON line per parameter set to ``OUT/instances.jsonl`` and skips the sets
already there, so it can be stopped and restarted.  ``summary`` writes ``OUT/summary.json`` and
prints the Markdown table kept in docs/performance.md.

Ranges (uniform unless stated; every other value at its default):

==========================  ==============================  =====================================
value                       range                           note
==========================  ==============================  =====================================
ego_mpc.gap_m               1 .. 6 m                        default 3
ego_mpc.v_ref_m_s           12 .. 25 m/s                    default 16
nv_mpc.v_ref_m_s            12 .. 25 m/s                    default 16
nv_mpc.ellipse_a_m          8 .. 20 m                       default 12
road.ramp_end_m             80 .. 250 m                     default 95
initial.nv_offset_m         -15 .. 15 m                     default 0
initial.ego_v0, nv_v0       8 .. 20 m/s                     defaults per study
nv_mpc.q                    base study's (A, B, C) or       half of the sets each
                            uniform on the simplex
ego weights q_v, q_a, q_ua, default x 2^U(-2, 2)            log-uniform, factor 1/4 .. 4
q_l, q_dul, terminal_weight
method                      nonadaptive, aimpc, cv, ca      in turn
==========================  ==============================  =====================================
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import time
from pathlib import Path

import numpy as np

from aimpc_drake.cli.bench import record_instances
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import available_backends, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb

SEED = 20261215
N = 15
RUN_LIMIT_S = 2.0   # per-step limit of the recording closed loop
BNB_LIMIT_S = 2.0   # the "no bnb step hits a 2 s limit"
GRB_LIMIT_S = 60.0  # gurobipy: long enough to prove every instance (it did, see summary)
METHODS = ("nonadaptive", "aimpc", "cv", "ca")
MODE = {"nonadaptive": "joint", "aimpc": "joint", "cv": "cv", "ca": "ca"}
REL_TOL = 1e-6


def sample(i: int):
    """Parameter set i (deterministic in SEED and i): (scenario, method, description)."""
    rng = np.random.default_rng([SEED, i])
    base = "ABC"[i % 3]
    sc = load_scenario(base)
    f = lambda: float(2.0 ** rng.uniform(-2, 2))  # noqa: E731
    p = sc.ego_mpc
    ego = dict(N=N, gap_m=rng.uniform(1, 6), v_ref_m_s=rng.uniform(12, 25),
               q_v=p.q_v * f(), q_a=p.q_a * f(), q_ua=p.q_ua * f(), q_l=p.q_l * f(),
               q_dul=p.q_dul * f(), terminal_weight=p.terminal_weight * f())
    nv = dict(v_ref_m_s=rng.uniform(12, 25), ellipse_a_m=rng.uniform(8, 20))
    if rng.uniform() < 0.5:
        q = rng.dirichlet(np.ones(3))
        nv["q"] = tuple(float(x) for x in q / q.sum())
    ini = dict(nv_offset_m=rng.uniform(-15, 15), ego_v0_m_s=rng.uniform(8, 20),
               nv_v0_m_s=rng.uniform(8, 20))
    road = dict(ramp_end_m=rng.uniform(80, 250))
    rnd = lambda d: {k: (v if isinstance(v, int) else round(float(v), 4)  # noqa: E731
                         if not isinstance(v, tuple) else tuple(round(x, 6) for x in v))
                     for k, v in d.items()}
    ego, nv, ini, road = rnd(ego), rnd(nv), rnd(ini), rnd(road)
    if "q" in nv:  # keep the simplex exact after rounding
        q = np.array(nv["q"])
        q[-1] = 1.0 - q[:-1].sum()
        nv["q"] = tuple(float(x) for x in q)
    sc = sc.replace(ego_mpc=ego, nv_mpc=nv, initial=ini, road=road)
    method = METHODS[i % len(METHODS)]
    desc = dict(set=i, base=base, method=method, ego_mpc=ego, nv_mpc=nv, initial=ini, road=road)
    return sc, method, desc


def _solve_all(sc, mode, instances, backend, limit):
    m = JointMiqp.from_scenario(sc, mode)
    prio = m.branch_priority()
    merge = StructuredMergeBnb(m)
    out, prev = [], None
    for inst in instances:
        upd = m.update(**inst)
        guess = m.shifted_guess(prev) if prev is not None else None
        c0 = time.process_time()
        res = solve(m.prog, backend=backend, time_limit_s=limit, initial_guess=guess,
                    branch_priority=prio, structured=merge.bound(upd))
        cpu_ms = 1e3 * (time.process_time() - c0)
        prev = m.unpack(res.get_x_val(), inst["t0"]) if res.is_success() else None
        out.append(dict(status=res.status, time_ms=1e3 * res.solve_time_s, cpu_ms=cpu_ms,
                        cost=float(res.get_optimal_cost()) if res.is_success() else None,
                        gap=float(res.mip_gap), nodes=int(res.nodes),
                        detail=res.detail[:200]))
    return out


def run(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "instances.jsonl"
    done = set()
    if path.exists():
        for line in path.read_text().splitlines():
            done.add(json.loads(line)["set"])
    if "gurobipy" not in available_backends():
        raise SystemExit("gurobipy is not usable here: the audit compares against it")
    for i in range(args.first, args.first + args.sets):
        if i in done:
            continue
        sc, method, desc = sample(i)
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            inst = record_instances(sc, method=method, time_limit_s=RUN_LIMIT_S)
        load0 = os.getloadavg()[0]
        b = _solve_all(sc, MODE[method], inst, "bnb", BNB_LIMIT_S)
        g = _solve_all(sc, MODE[method], inst, "gurobipy", GRB_LIMIT_S)
        rec = dict(desc, load1=[load0, os.getloadavg()[0]], steps=len(inst), bnb=b, grb=g,
                   wall_s=time.perf_counter() - t0)
        with path.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        nb = sum(r["status"] == "optimal" for r in b)
        print(f"set {i} {method} {desc['base']}: {len(inst)} steps, bnb optimal {nb}, "
              f"bnb max {max((r['time_ms'] for r in b), default=0):.1f} ms, "
              f"load {load0:.1f}, {rec['wall_s']:.1f} s", flush=True)


def _agree(rb, rg) -> tuple[bool, bool]:
    """(status agrees, cost agrees) for one instance."""
    def cls(s):
        return "optimal" if s == "optimal" else ("infeasible" if s == "infeasible" else s)
    st = cls(rb["status"]) == cls(rg["status"])
    if not st or rb["status"] != "optimal":
        return st, st
    c = abs(rb["cost"] - rg["cost"]) <= REL_TOL * max(1.0, abs(rg["cost"]))
    return st, c


def cpu_stats(recs):
    """Process CPU time per solve [ms] (all threads: gurobipy's count in full), where recorded:
    unlike wall time it does not grow with the other sessions' load on the shared cores."""
    c = np.array([r["cpu_ms"] for r in recs if "cpu_ms" in r])
    if not c.size:
        return None
    return dict(n=int(c.size), median=float(np.median(c)), p95=float(np.percentile(c, 95)),
                p99=float(np.percentile(c, 99)), max=float(c.max()))


def summary(args) -> None:
    path = Path(args.out) / "instances.jsonl"
    sets = [json.loads(line) for line in path.read_text().splitlines()]
    rows = [(s, rb, rg) for s in sets for rb, rg in zip(s["bnb"], s["grb"])]
    tb = np.array([rb["time_ms"] for _, rb, _ in rows])
    tg = np.array([rg["time_ms"] for _, _, rg in rows])
    st_dis, cost_dis, worse = [], [], []
    for s, rb, rg in rows:
        a, c = _agree(rb, rg)
        if not a:
            st_dis.append((s["set"], rb["status"], rg["status"]))
        elif not c:
            cost_dis.append((s["set"], rb["cost"], rg["cost"]))
    from collections import Counter
    pct = lambda t, q: float(np.percentile(t, q))  # noqa: E731
    res = dict(
        n_sets=len(sets), n_instances=len(rows),
        bnb_status=dict(Counter(rb["status"] for _, rb, _ in rows)),
        grb_status=dict(Counter(rg["status"] for _, _, rg in rows)),
        bnb_ms=dict(median=pct(tb, 50), p95=pct(tb, 95), p99=pct(tb, 99), max=float(tb.max())),
        grb_ms=dict(median=pct(tg, 50), p95=pct(tg, 95), p99=pct(tg, 99), max=float(tg.max())),
        median_ratio=pct(tg, 50) / pct(tb, 50),
        bnb_cpu_ms=cpu_stats([rb for _, rb, _ in rows]),
        grb_cpu_ms=cpu_stats([rg for _, _, rg in rows]),
        per_instance_ratio_median=float(np.median(tg / tb)),
        status_disagreements=st_dis, cost_disagreements=cost_dis,
        bnb_hit_limit=int(sum(rb["status"].startswith("time_limit") for _, rb, _ in rows)),
        load1_range=[min(min(s["load1"]) for s in sets), max(max(s["load1"]) for s in sets)],
        per_method={m: dict(n=int(sum(s["method"] == m for s, _, _ in rows)),
                            bnb_median_ms=pct([rb["time_ms"] for s, rb, _ in rows
                                               if s["method"] == m], 50),
                            bnb_max_ms=max(rb["time_ms"] for s, rb, _ in rows
                                           if s["method"] == m))
                    for m in METHODS if any(s["method"] == m for s in sets)},
        small_gap=None,
    )
    sg = [rb["time_ms"] for s, rb, _ in rows if s["ego_mpc"]["gap_m"] < 2.7]
    if sg:
        res["small_gap"] = dict(n=len(sg), median_ms=pct(sg, 50), max_ms=max(sg),
                                note="gap < 2.7 m: 2 (L + gap) <= v_max dt, side flips possible")
    Path(args.out, "summary.json").write_text(json.dumps(res, indent=1))
    b, g = res["bnb_ms"], res["grb_ms"]
    print(f"{res['n_sets']} parameter sets, {res['n_instances']} closed-loop MIQPs at N = {N}; "
          f"load average {res['load1_range'][0]:.1f}-{res['load1_range'][1]:.1f}\n")
    print("| backend | median ms | p95 ms | p99 ms | max ms | statuses |")
    print("|---|---|---|---|---|---|")
    for name, t, st in (("bnb", b, res["bnb_status"]), ("gurobipy", g, res["grb_status"])):
        sts = ", ".join(f"{k} {v}" for k, v in sorted(st.items()))
        print(f"| {name} | {t['median']:.1f} | {t['p95']:.1f} | {t['p99']:.1f} | "
              f"{t['max']:.1f} | {sts} |")
    cb, cg = res["bnb_cpu_ms"], res["grb_cpu_ms"]
    if cb and cg:
        print("\nCPU time per solve (process time, all threads) [ms]:\n")
        print("| backend | median | p95 | p99 | max |")
        print("|---|---|---|---|---|")
        for name, c in (("bnb", cb), ("gurobipy", cg)):
            print(f"| {name} | {c['median']:.1f} | {c['p95']:.1f} | {c['p99']:.1f} | "
                  f"{c['max']:.1f} |")
        print(f"\nCPU ratio of medians gurobipy / bnb: {cg['median'] / cb['median']:.1f}x")
    print(f"\nratio of medians gurobipy / bnb: {res['median_ratio']:.1f}x "
          f"(per-instance ratio, median: {res['per_instance_ratio_median']:.1f}x); "
          f"status disagreements: {len(st_dis)}; cost disagreements (> {REL_TOL:g} rel): "
          f"{len(cost_dis)}; bnb steps at the {BNB_LIMIT_S:g} s limit: {res['bnb_hit_limit']}")
    if res["small_gap"]:
        s = res["small_gap"]
        print(f"gap < 2.7 m (side flips possible): {s['n']} MIQPs, bnb median "
              f"{s['median_ms']:.1f} ms, max {s['max_ms']:.1f} ms")
    for m, v in res["per_method"].items():
        print(f"  {m}: {v['n']} MIQPs, bnb median {v['bnb_median_ms']:.1f} ms, "
              f"max {v['bnb_max_ms']:.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--sets", type=int, default=120)
    r.add_argument("--first", type=int, default=0)
    r.add_argument("--out", default="results/bnb_envelope")
    s = sub.add_parser("summary")
    s.add_argument("--out", default="results/bnb_envelope")
    a = ap.parse_args()
    (run if a.cmd == "run" else summary)(a)


if __name__ == "__main__":
    main()
