"""How the exact structured branch-and-bound scales with the number of NVs.

For each NV count K (lane configurations below) the script records closed-loop-like K-NV
programs at N = 15 and solves every one of them, in the same run and interleaved instance by
instance, with ``bnb`` (the structured merge branch-and-bound, as the ego controller calls
it), gurobipy (the seam condenses where the pip licence's size limit needs it) and, on every
``--scip-every``-th instance, SCIP.  Per instance: statuses, costs, the seam's wall time, the
process CPU time and nodes, and the load average.

Instances: receding-horizon rollouts of the K-NV MIQP itself from random merge situations (the
ego on the ramp at 10..16 m/s, the target-lane NVs listed leader first with gaps of
L + gap + 0..12 m around it, left-lane NVs anywhere, speeds 10..16 m/s, true weights uniform on
the simplex).  At each 0.4 s step the ego applies its plan's first command and every NV its own
planned first command plus N(0, 0.3^2) m/s^2 (clipped to its admissible range), so the states
are those of a closed loop whose NVs behave nearly as the ego predicts; a step without a plan
brakes the ego (-2 m/s^2, lane held) and lets the NVs cruise.  20 steps (8 s) per episode.

    python analysis/k_scaling.py run --out results/k_scaling [--episodes 4] [--quick]
    python analysis/k_scaling.py summary --out results/k_scaling  # performance.md

    python analysis/k_scaling.py retime --out results/k_scaling   # bnb alone again

``run`` appends one JSON line per instance to ``OUT/instances.jsonl`` and skips episodes
already there (resumable).  ``summary`` writes ``OUT/summary.json`` and prints the table.

==========  =====================  ==========================================
row         lanes of the NVs       situation
==========  =====================  ==========================================
K = 1       1                      the paper's single NV
K = 2       1, 1                   a leader and a follower (gap)
K = 3       1, 1, 1                a platoon of three
K = 4       1, 1, 1, 2             a platoon and a left-lane car
K = 6       1, 1, 1, 1, 2, 2       four in the target lane, two in the left
K = 2L      1, 2                   one NV per main lane (two_lanes)
K = 4R      1, 1, 1, 1             four in the target lane
==========  =====================  ==========================================
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario
from aimpc_drake.solvers import available_backends, solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from aimpc_drake.solvers.merge_instances import rollout

N = 15
STEPS = 20
SEED = 20261215
CONFIGS = {"1": (1,), "2": (1, 1), "3": (1, 1, 1), "4": (1, 1, 1, 2),
           "6": (1, 1, 1, 1, 2, 2), "2L": (1, 2), "4R": (1, 1, 1, 1)}
NV_NOISE = 0.3       # [m/s^2] std of the NVs' command deviation from the ego's prediction
GRB_LIMIT_S = 60.0   # long enough to prove every instance (the summary counts time limits)
SCIP_LIMIT_S = 60.0
REL_TOL = 1e-6       # costs agree to this, relative


def _scenario():
    return load_scenario("A").replace(ego_mpc={"N": N})


def _solve_all(m, handler, inst, scip):
    upd = m.update(**{k: (np.array(v) if isinstance(v, list) else v) for k, v in inst.items()})
    rec = {"load1": os.getloadavg()[0]}
    runs = [("bnb", dict(backend="bnb", structured=handler.bound(upd))),
            ("gurobipy", dict(backend="gurobipy", time_limit_s=GRB_LIMIT_S))]
    if scip:
        runs.append(("scip", dict(backend="scip", time_limit_s=SCIP_LIMIT_S)))
    for name, kw in runs:
        t0, c0 = time.perf_counter(), time.process_time()
        r = solve(m.prog, **kw)
        rec[name] = {"status": r.status, "wall_s": time.perf_counter() - t0,
                     "cpu_s": time.process_time() - c0,
                     "solve_s": r.solve_time_s, "nodes": int(r.nodes),
                     "cost": float(r.get_optimal_cost()) if r.is_success() else None,
                     "gap": float(r.mip_gap) if np.isfinite(r.mip_gap) else None}
    return rec


def cmd_run(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "instances.jsonl"
    done = set()
    if path.exists():
        for line in path.read_text().splitlines():
            r = json.loads(line)
            done.add((r["config"], r["episode"]))
    have = available_backends()
    if "gurobipy" not in have:
        raise SystemExit("gurobipy is not usable here: the comparison needs it")
    scip_ok = "scip" in have
    sc = _scenario()
    configs = args.configs.split(",")
    episodes = 1 if args.quick else args.episodes
    with path.open("a") as f:
        for ep in range(episodes):
            for name in configs:
                if (name, ep) in done:
                    continue
                lanes = CONFIGS[name]
                m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [sc.nvs[0].v_ref] * len(lanes),
                              "joint", nv_lanes=lanes)
                rng = np.random.default_rng([SEED, ep, len(lanes), sum(lanes)])
                insts = rollout(m, rng, STEPS, NV_NOISE)
                handler = StructuredMergeBnb(m)
                every = max(1, args.scip_every // 2) if len(lanes) >= 6 else args.scip_every
                for step, inst in enumerate(insts):
                    rec = _solve_all(m, handler, inst, scip_ok and step % every == 0)
                    rec.update(config=name, K=len(lanes), lanes=list(lanes), episode=ep,
                               step=step, instance=inst)
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                b = [json.loads(x) for x in path.read_text().splitlines()[-len(insts):]]
                print(f"K={name} episode {ep}: bnb median "
                      f"{1e3 * np.median([r['bnb']['wall_s'] for r in b]):.1f} ms, "
                      f"statuses {sorted({r['bnb']['status'] for r in b})}", flush=True)


PROVEN = ("optimal", "infeasible")


def _compare(bnb, other):
    """How another solver's answer relates to bnb's: 'agree' (same status and, if feasible,
    the same optimum to REL_TOL), 'unproven' (a time limit), 'refused' (an error, e.g. the pip
    licence refusing the model even condensed), 'other_wrong' (its proven optimum is above
    bnb's verified feasible point, or it calls a program infeasible that bnb solved), or
    'bnb_wrong' (anything else: its optimum below bnb's, or bnb's status unproven)."""
    if other["status"] == "error":
        return "refused"
    if other["status"] not in PROVEN:
        return "unproven"
    if bnb["status"] == other["status"] and (
            bnb["cost"] is None or abs(bnb["cost"] - other["cost"])
            <= REL_TOL * max(1.0, abs(other["cost"]))):
        return "agree"
    if bnb["status"] == "optimal" and (other["status"] == "infeasible"
                                       or other["cost"] > bnb["cost"]):
        return "other_wrong"
    return "bnb_wrong"


def _counts(pairs):
    out = {k: 0 for k in ("agree", "unproven", "refused", "other_wrong", "bnb_wrong")}
    for b, o in pairs:
        out[_compare(b, o)] += 1
    return out


def summarise(records):
    rows = {}
    for name in CONFIGS:
        rs = [r for r in records if r["config"] == name]
        if not rs:
            continue
        bt = np.array([r["bnb"]["wall_s"] for r in rs]) * 1e3
        bc = np.array([r["bnb"].get("cpu_s", np.nan) for r in rs]) * 1e3
        ok = [r for r in rs if r["gurobipy"]["status"] != "error"]  # the licence refused
        gt = np.array([r["gurobipy"]["wall_s"] for r in ok]) * 1e3
        bt_ok = np.array([r["bnb"]["wall_s"] for r in ok]) * 1e3
        nodes = np.array([r["bnb"]["nodes"] for r in rs])
        sc = [r for r in rs if "scip" in r]
        st = np.array([r["scip"]["wall_s"] for r in sc]) * 1e3
        proven = sum(r["bnb"]["status"] in ("optimal", "infeasible") for r in rs)
        rows[name] = {
            "K": rs[0]["K"], "lanes": rs[0]["lanes"], "n": len(rs),
            "feasible": sum(r["bnb"]["status"] == "optimal" for r in rs),
            "bnb_proven": proven,
            "bnb_ms": [float(np.median(bt)), float(np.percentile(bt, 95)), float(bt.max())],
            "bnb_cpu_ms": [float(np.median(bc)), float(np.percentile(bc, 95)), float(bc.max())],
            "bnb_nodes": [float(np.median(nodes)), float(nodes.max())],
            "gurobipy_ms": ([float(np.median(gt)), float(np.percentile(gt, 95)),
                             float(gt.max())] if len(ok) else None),
            "ratio_median": float(np.median(gt) / np.median(bt_ok)) if len(ok) else None,
            "ratio_per_instance_median": float(np.median(gt / bt_ok)) if len(ok) else None,
            "gurobipy": _counts((r["bnb"], r["gurobipy"]) for r in rs),
            "scip_n": len(sc),
            "scip_ms": [float(np.median(st)), float(st.max())] if len(sc) else None,
            "scip": _counts((r["bnb"], r["scip"]) for r in sc),
            "load1": [float(min(r["load1"] for r in rs)), float(max(r["load1"] for r in rs))],
        }
    return rows


def table(rows):
    lines = ["| K | lanes | programs (feasible) | bnb wall median / p95 / max [ms] | bnb CPU "
             "median / p95 / max [ms] | nodes median / max | gurobipy median / p95 / max [ms] "
             "| median ratio | gurobipy: agree / refused / unproven / wrong | SCIP: programs, "
             "median [ms], agree / unproven / wrong | bnb wrong |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        b, c, nd, g = r["bnb_ms"], r["bnb_cpu_ms"], r["bnb_nodes"], r["gurobipy_ms"]
        gc, scc = r["gurobipy"], r["scip"]
        gtxt = f"{g[0]:.0f} / {g[1]:.0f} / {g[2]:.0f}" if g else "refused"
        rtxt = f"{r['ratio_median']:.0f}x" if r["ratio_median"] else "—"
        stxt = (f"{r['scip_n']}, {r['scip_ms'][0]:.0f}, {scc['agree']} / {scc['unproven']} / "
                f"{scc['other_wrong']}" if r["scip_n"] else "—")
        lines.append(
            f"| {name} | {','.join(map(str, r['lanes']))} | {r['n']} ({r['feasible']}) | "
            f"{b[0]:.1f} / {b[1]:.1f} / {b[2]:.1f} | {c[0]:.1f} / {c[1]:.1f} / {c[2]:.1f} | "
            f"{nd[0]:.0f} / {nd[1]:.0f} | {gtxt} | {rtxt} | {gc['agree']} / {gc['refused']} / "
            f"{gc['unproven']} / {gc['other_wrong']} | {stxt} | "
            f"{gc['bnb_wrong'] + scc['bnb_wrong']} |")
    return "\n".join(lines)


def cmd_summary(args):
    out = Path(args.out)
    records = [json.loads(x) for x in (out / "instances.jsonl").read_text().splitlines()]
    rows = summarise(records)
    (out / "summary.json").write_text(json.dumps(rows, indent=1))
    print(table(rows))


def cmd_retime(args):
    """bnb alone on the recorded programs again (e.g. on a quieter machine or after a change):
    wall and CPU median / p95 / max per K and whether every status and cost is reproduced."""
    out = Path(args.out)
    records = [json.loads(x) for x in (out / "instances.jsonl").read_text().splitlines()]
    sc = _scenario()
    res = {}
    for name in CONFIGS:
        rs = [r for r in records if r["config"] == name]
        if not rs:
            continue
        lanes = CONFIGS[name]
        m = JointMiqp(sc.vehicle, sc.road, sc.ego_mpc, [sc.nvs[0].v_ref] * len(lanes), "joint",
                      nv_lanes=lanes)
        handler = StructuredMergeBnb(m)
        wall, cpu, same = [], [], 0
        for r in rs:
            upd = m.update(**{k: (np.array(v) if isinstance(v, list) else v)
                              for k, v in r["instance"].items()})
            t0, c0 = time.perf_counter(), time.process_time()
            x = solve(m.prog, backend="bnb", structured=handler.bound(upd))
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            b = r["bnb"]
            same += x.status == b["status"] and (
                b["cost"] is None or abs(x.get_optimal_cost() - b["cost"])
                <= REL_TOL * max(1.0, abs(b["cost"])))
        w, c = 1e3 * np.array(wall), 1e3 * np.array(cpu)
        res[name] = {"n": len(rs), "reproduced": int(same),
                     "wall_ms": [float(np.median(w)), float(np.percentile(w, 95)), float(w.max())],
                     "cpu_ms": [float(np.median(c)), float(np.percentile(c, 95)), float(c.max())],
                     "load1": os.getloadavg()[0]}
        print(f"K={name}: {len(rs)} programs, {same} reproduced; wall "
              f"{res[name]['wall_ms'][0]:.1f} / {res[name]['wall_ms'][1]:.1f} / "
              f"{res[name]['wall_ms'][2]:.1f} ms, CPU {res[name]['cpu_ms'][0]:.1f} / "
              f"{res[name]['cpu_ms'][1]:.1f} / {res[name]['cpu_ms'][2]:.1f} ms, load "
              f"{res[name]['load1']:.1f}", flush=True)
    (out / "retime.json").write_text(json.dumps(res, indent=1))


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--out", default="results/k_scaling")
    r.add_argument("--episodes", type=int, default=8)
    r.add_argument("--configs", default="1,2,3,4,6,2L,4R")
    r.add_argument("--scip-every", type=int, default=4)
    r.add_argument("--quick", action="store_true", help="one episode per K")
    s = sub.add_parser("summary")
    s.add_argument("--out", default="results/k_scaling")
    t = sub.add_parser("retime", help="bnb alone on the recorded programs again")
    t.add_argument("--out", default="results/k_scaling")
    args = ap.parse_args()
    {"run": cmd_run, "summary": cmd_summary, "retime": cmd_retime}[args.cmd](args)


if __name__ == "__main__":
    main()
