"""Closed-loop throughput: two checkouts of the package timed side by side on the same loops.

    python analysis/throughput.py --a /path/to/checkout_A --b . --rounds 3 --out results/throughput
    python analysis/throughput.py --b . --profile --out results/throughput   # profile only
    python analysis/throughput.py --a A --b B --sweep --out results/throughput

The loop set (fixed, the same for every checkout): every method (aimpc, nonadaptive, oracle, cv,
ca), backend ``bnb``, on
  - K = 1: the paper's scenarios A, B, C and ``--random1`` random situations of the sweep's
    random study (``aimpc_drake.sweep.space.build_scenarios``, seed ``--seed``);
  - K = 3: the built-in ``platoon`` scenario and ``--random3`` random K = 3 situations (the
    sweep's space with ``n_nv = (3, 3)``, the same seed).
Each loop runs on a :class:`~aimpc_drake.sweep.runner.LoopRunner` (the sweep's worker: diagrams
built once, re-run by resetting the Context) with ``hindrance=False`` (the undisturbed-NV
reference run is not part of the loop; the sweep caches it per scenario); the runner keeps
every loop's diagram (``max_cached`` = the set's size), so a timed loop builds nothing.  A
diagram's build is part of the sweep's figures (``--sweep``), where a structure the worker has
not cached yet builds one.  A child process per
checkout (``PYTHONPATH=<checkout>``, ``OPENBLAS_NUM_THREADS=1``) first runs every loop once
with the ego's initial speed moved by 1e-3 m/s (warm-up: diagram builds, imports; the states
differ, so no memo of exact states already holds a timed loop's); the heap is settled
(``gc.collect``, ``gc.freeze``, untimed) after the warm-up and after every timed loop as the
sweep's workers settle it; per loop it records the wall time (``perf_counter``) and the CPU
time (``process_time``) of ``runner.run`` and the result (``RunResult.to_json()`` without the
solver wall times).  The timing runs in lock step: both checkouts' children stay alive, and
every one of ``--rounds`` rounds runs each loop in A and in B back to back, the order
alternating from loop to loop and from round to round.  The two times of a pair are then taken
within a second of each other, so a drift of the machine's speed (on a VM, up to 2x within
minutes) hits both alike.

Printed and written to ``--out``/``throughput.json``:
  - per K and checkout: the median over loops of each loop's median time, the median over
    loops of each loop's fastest run, the median and p95 over all timed runs, wall and CPU; the
    ratio A / B of each (B faster: ratio > 1) and of each round's medians; and per loop the
    median over rounds of its pairs' ratio (``paired_ratio_A_over_B``), its median over loops
    and per method;
  - the equality check: every numeric leaf of every loop's result in B against A (relative or
    absolute difference <= ``--tol``, default 1e-6; strings and booleans equal), with the
    differences listed;
  - ``--profile``: one more child per checkout under ``cProfile`` (one warm pass), the time by
    component (``profile_groups``: the lateral roll-outs, the rest of ``JointMiqp.update``, the
    node QPs, the LP cross-checks of infeasible nodes, the rest of the branch-and-bound, Drake's
    ``Solve`` (the NV QCQP's SNOPT, the estimator's Clarabel), the rest of the NV QCQP, the
    Simulator's deep copies of abstract states, the plants, the rest) and the top functions;
  - ``--instructions``: one more child per checkout (both at once) under valgrind's callgrind,
    instrumented only around each timed loop (``callgrind_control``, a dump per loop): the
    instructions each loop executes, per K their median and sum, and the ratios A / B.  The
    instrumented pass runs some 50 times slower, so it runs without the MIQP's per-step
    wall-time limit (``INSTR_TIME_LIMIT_S``; a native pass never reaches it), and its results
    are compared with a native pass's within ``--tol`` (``instructions_vs_native``: valgrind's
    virtual CPU makes BLAS pick other kernels, which moves aiMPC's fits at round-off).  A
    count does not move with the machine's speed or load, so it compares checkouts on a VM
    whose speed drifts by more than the difference; it weighs every instruction alike (a cache
    miss or a slow division counts one), so it is the code's cost, not the time;
  - ``--sweep``: per checkout, interleaved, ``aimpc sweep --samples S --seed 0 --backend bnb
    --workers 2`` (``--sweep-samples``, its 4 default methods, start-up included) timed as a
    command: closed loops per hour of wall time; and each executor's steady throughput, CPU time
    of its process tree per row (``2 x 3600 / CPU per row`` is what two free cores would do) and
    per-run overhead on the same tasks (``analysis/sweep_throughput.py``'s ``measure``: the
    local pool and a Dask LocalCluster, 2 workers each), also interleaved; ``--sweep-rounds``
    rounds (default 2), ``--sweep-parts`` picks the measurements (default ``cli,local2,dask2``).

``--quick``: K = 1 A, B, C and one random, K = 3 platoon only, 1 round.  The machine's
load average (``os.getloadavg``) is recorded around every child.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

METHODS = ("aimpc", "nonadaptive", "oracle", "cv", "ca")
WARMUP_EPS_M_S = 1e-3  # [m/s] the warm-up pass's change of the ego's initial speed (below)
HERE = Path(__file__).resolve()


# ----------------------------------------------------------------------------- the child side
def loop_set(random1: int, random3: int, seed: int, k3: bool = True):
    """[(loop id, K, Scenario)] of the benchmark (see the module docstring)."""
    from aimpc_drake.params import SweepSpace, load_scenario, scenario_from_dict
    from aimpc_drake.sweep.space import build_scenarios

    out = [(f"k1-{n}", 1, load_scenario(n)) for n in ("A", "B", "C")]
    if random1:
        scs, _ = build_scenarios(samples=random1, seed=seed)
        out += [(f"k1-{s['scenario_id']}", 1, scenario_from_dict(s["scenario"])) for s in scs]
    if k3:
        out.append(("k3-platoon", 3, load_scenario("platoon")))
        if random3:
            scs, _ = build_scenarios(samples=random3, seed=seed, space=SweepSpace(n_nv=(3, 3)))
            out += [(f"k3-{s['scenario_id']}", 3, scenario_from_dict(s["scenario"]))
                    for s in scs]
    return out


def flatten(obj, prefix="") -> dict:
    """{path: leaf} of a JSON-like value; a one-element list is its element (so a K = 1
    per-NV list compares with the scalar)."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(obj, (list, tuple)):
        if len(obj) == 1 and not isinstance(obj[0], (list, tuple, dict)):
            return {prefix: obj[0]}
        out = {}
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}[{i}]"))
        return out
    if isinstance(obj, (np.floating, np.integer)):
        obj = obj.item()
    return {prefix: obj}


def result_leaves(res) -> dict:
    doc = res.to_json()
    doc.pop("solve_time_ms", None)   # wall times, not results
    return flatten(doc)


def perturbed(sc, eps: float):
    """The scenario with the ego's initial speed moved by ``eps`` m/s (down if up would leave
    the admissible envelope): a change far below any sensor's resolution, to measure how far
    the closed loop carries a round-off-sized difference."""
    import dataclasses

    ini = sc.initial
    for v in (ini.ego_v0_m_s + eps, ini.ego_v0_m_s - eps):
        try:
            return dataclasses.replace(sc, initial=dataclasses.replace(ini, ego_v0_m_s=v))
        except ValueError:
            continue
    raise SystemExit(f"{sc.name}: cannot move the initial speed by {eps} m/s")


def settle() -> None:
    """Collect what a loop left and freeze what survives (the diagrams kept for the next
    runs), untimed after the warm-up and after every timed loop, as the sweep's workers do
    after each loop (``sweep.engine.settle_heap``; here in the script, so that both checkouts
    get it): a collection inside a timed loop then walks that loop's objects, not the heap of
    every cached diagram."""
    import gc

    gc.collect()
    gc.freeze()


INSTR_TIME_LIMIT_S = 1e6   # [s] the per-step limit of an instrumented pass: none in effect


class Bench:
    """The loop set in this process (the package from PYTHONPATH), warmed up: ``run(key)``
    times one loop of it."""

    def __init__(self, spec: dict):
        from aimpc_drake.sweep.runner import LoopRunner

        loops = loop_set(spec["random1"], spec["random3"], spec["seed"], spec.get("k3", True))
        if spec.get("perturb"):
            loops = [(lid, k, perturbed(sc, spec["perturb"])) for lid, k, sc in loops]
        self.loops = {f"{lid}/{m}": (k, sc, m) for lid, k, sc in loops
                      for m in spec["methods"]}
        # Every loop's diagram stays cached (a smaller LRU would rebuild each one in every
        # pass): the timed passes are warm loops, as in a sweep whose scenarios share a
        # structure.  Under callgrind a loop runs some 50 times slower: a step would pass the
        # MIQP's wall-time limit and take another path, so the instrumented pass runs without
        # one (a native pass never reaches it; its results are compared with a native pass's,
        # see main).
        self.runner = LoopRunner("bnb", max_cached=len(self.loops),
                                 time_limit_s=INSTR_TIME_LIMIT_S if spec.get("instructions")
                                 else None)
        # Warm-up pass: diagram builds, first-call costs.  It runs each loop with the ego's
        # initial speed moved by WARMUP_EPS_M_S, so that no memo of exact states (the package
        # keeps several, each a pure function of its key) holds the timed loop's states
        # beforehand: a timed loop costs what a new scenario of the same structure costs in a
        # sweep.
        for k, sc, m in self.loops.values():
            self.runner.run(perturbed(sc, WARMUP_EPS_M_S), m, hindrance=False)
        settle()

    def run(self, key: str, prof=None, grind=None):
        """``(K, wall [s], CPU [s], result leaves)`` of one timed run of loop ``key``, the heap
        settled after it (untimed)."""
        k, sc, m = self.loops[key]
        if prof is not None:
            prof.enable()
        if grind is not None:
            grind("-i", "on")
        c0, t0 = time.process_time(), time.perf_counter()
        res = self.runner.run(sc, m, hindrance=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if grind is not None:
            grind("-i", "off")
            grind(f"--dump=K{k}~{key}")
        if prof is not None:
            prof.disable()
        leaves = result_leaves(res)
        settle()
        return k, wall, cpu, leaves


def child(spec: dict) -> dict:
    """Run the loop set ``spec["reps"]`` times in this process (profile, instructions)."""
    import cProfile
    import pstats

    import aimpc_drake

    bench = Bench(spec)
    prof = cProfile.Profile() if spec.get("profile") else None
    # Under callgrind (--instructions): each timed loop alone instrumented and dumped, named.
    grind = ((lambda *a: subprocess.run(["callgrind_control", *a, str(os.getpid())],
                                         capture_output=True, check=True))
             if spec.get("instructions") else None)
    results, times = {}, {}
    for rep in range(spec["reps"]):
        for key in bench.loops:
            k, wall, cpu, leaves = bench.run(key, prof, grind)
            if rep == 0:
                results[key] = leaves
            times.setdefault(key, {"K": k, "wall": [], "cpu": []})
            times[key]["wall"].append(wall)
            times[key]["cpu"].append(cpu)
    out = {"package": str(Path(aimpc_drake.__file__).resolve().parents[1]),
           "times": times, "results": results}
    if prof is not None:
        out["profile"] = profile_groups(pstats.Stats(prof))
    return out


def serve(spec: dict) -> None:
    """The lock-step child: warm up, say ``ready``, then run the loop named on each line of
    stdin and answer with its times and result (one JSON line each) until EOF.  Anything the
    package prints goes to stderr, so that stdout holds the answers only."""
    import aimpc_drake

    answers = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    bench = Bench(spec)
    answers.write(json.dumps({"ready": str(Path(aimpc_drake.__file__).resolve().parents[1]),
                              "keys": list(bench.loops)}) + "\n")
    answers.flush()
    for line in sys.stdin:
        key = line.strip()
        if not key:
            continue
        k, wall, cpu, leaves = bench.run(key)
        answers.write(json.dumps({"K": k, "wall": wall, "cpu": cpu, "results": leaves})
                      + "\n")
        answers.flush()


#: The functions the profile's components are made of: name -> (file suffix, function name).
FUNCS = {
    "lateral_fine": ("joint_miqp.py", "lateral_fine"),
    "lateral_reach": ("joint_miqp.py", "lateral_reach"),
    "miqp_update": ("joint_miqp.py", "update"),
    "bnb_solve": ("merge_bnb.py", "solve_update"),
    "node_qp": ("daqp_qp.py", "solve"),
    "lp": ("daqp_qp.py", "_lp_infeasible"),
    "drake_solve": ("~", "<built-in method pydrake.solvers.Solve>"),
    "nv_solve": ("nv_qcqp.py", "solve"),
    "nv_attempt": ("nv_qcqp.py", "_attempt"),
    "deepcopy": ("copy.py", "deepcopy"),
    "plant_out": ("linear_plant.py", "_calc_state"),
    "plant_step": ("linear_plant.py", "_to_step_start"),
}


def profile_groups(st) -> dict:
    """Seconds per component of a cProfile run: cumulative times of the functions above, each
    nested component subtracted from the one around it, so that the components add up."""
    total = max(v[3] for v in st.stats.values())   # the outermost cumulative time
    cum = dict.fromkeys(FUNCS, 0.0)
    solve_in_nv = 0.0
    for (fn, _, name), (_, _, tt, ct, callers) in st.stats.items():
        for key, (suf, fname) in FUNCS.items():
            if fn.endswith(suf) and name == fname:
                cum[key] += ct
                if key == "drake_solve":   # the NV QCQP's share of Drake's Solve
                    solve_in_nv = sum(c[3] for (cf, _, cn), c in callers.items()
                                      if cf.endswith("nv_qcqp.py") and cn == "_attempt")
    lateral = cum["lateral_fine"] + cum["lateral_reach"]
    groups = {
        "lateral roll-outs (JointMiqp.lateral_fine, lateral_reach)": lateral,
        "rest of JointMiqp.update": cum["miqp_update"] - lateral,
        "node QPs (DAQP and the Python around it)": cum["node_qp"] - cum["lp"],
        "LP cross-checks of infeasible nodes (HiGHS)": cum["lp"],
        "rest of the structured branch-and-bound": cum["bnb_solve"] - cum["node_qp"],
        "Drake Solve (NV QCQP: SNOPT; estimator: Clarabel)": cum["drake_solve"],
        "rest of the NV QCQP (guesses, checks, roll-outs)": cum["nv_solve"] - solve_in_nv,
        "deepcopy of abstract states (Simulator)": cum["deepcopy"],
        "plants (LinearPlant state and step start)": cum["plant_out"] + cum["plant_step"],
    }
    groups["rest (controllers' Python, estimator windows, Simulator, logging)"] = (
        total - sum(groups.values()))
    top = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:15]
    return {"total_s": total, "groups_s": groups,
            "top_tottime": [[f"{Path(fn).name}:{ln}({name})", tt, nc]
                            for (fn, ln, name), (_, nc, tt, _, _) in top]}


def sweep_child(spec: dict) -> dict:
    """One executor's steady throughput and overhead (sweep_throughput.measure) on this
    checkout's package; the helper script is this script's sibling."""
    import importlib.util

    import aimpc_drake  # noqa: F401 - the checkout's package first
    from aimpc_drake.sweep.space import build_scenarios
    from aimpc_drake.sweep.study import plan, provenance

    st_spec = importlib.util.spec_from_file_location("sweep_throughput",
                                                     HERE.parent / "sweep_throughput.py")
    st = importlib.util.module_from_spec(st_spec)
    st_spec.loader.exec_module(st)
    scs, _ = build_scenarios(samples=spec["samples"], seed=0)
    tasks = plan(scs, list(SWEEP_METHODS), "bnb", None, provenance())
    kw = {"local2": {"workers": 2}, "dask2": {"dask_local": 2}}[spec["executor"]]
    return st.measure(spec["executor"], tasks, **kw)


SWEEP_METHODS = ("aimpc", "nonadaptive", "cv", "ca")   # aimpc sweep's default methods


# ---------------------------------------------------------------------------- the parent side
def run_child(checkout: Path, spec: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout), OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        sp, op = Path(tmp) / "spec.json", Path(tmp) / "out.json"
        sp.write_text(json.dumps(spec))
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        cmd = [sys.executable, str(HERE), "--child", str(sp), str(op)]
        if spec.get("instructions"):   # the same child under callgrind, nothing instrumented
            env["PYTHONHASHSEED"] = "0"   # until it turns it on around each timed loop
            cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no",
                   f"--callgrind-out-file={tmp}/cg.%p", *cmd]
        r = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"child for {checkout} failed:\n{r.stderr[-3000:]}")
        out = json.loads(op.read_text())
        if spec.get("instructions"):
            out["instructions"] = read_dumps(Path(tmp))
    out["load"] = [load0, os.getloadavg()]
    out["child_wall_s"] = time.perf_counter() - t0
    return out


class LockstepChild:
    """A :func:`serve` child of one checkout: ``run(key)`` has it time one loop."""

    def __init__(self, checkout: Path, spec: dict, tmp: Path, tag: str):
        env = dict(os.environ, PYTHONPATH=str(checkout), OPENBLAS_NUM_THREADS="1")
        sp = tmp / f"spec_{tag}.json"
        sp.write_text(json.dumps(spec))
        self.checkout, self.err = checkout, open(tmp / f"stderr_{tag}.txt", "w+")
        self.p = subprocess.Popen([sys.executable, str(HERE), "--serve", str(sp)], env=env,
                                  cwd=tmp, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=self.err, text=True)

    def _read(self) -> dict:
        line = self.p.stdout.readline()
        if not line:
            self.p.wait()
            self.err.seek(0)
            raise SystemExit(f"child for {self.checkout} failed:\n{self.err.read()[-3000:]}")
        return json.loads(line)

    def ready(self) -> list[str]:
        return self._read()["keys"]

    def run(self, key: str) -> dict:
        self.p.stdin.write(key + "\n")
        self.p.stdin.flush()
        return self._read()

    def close(self) -> None:
        self.p.stdin.close()
        self.p.wait()
        self.err.close()


def lockstep(checkouts: dict, spec: dict, rounds: int, perturb_b: float) -> dict:
    """Both checkouts' children alive at once, driven loop by loop: every round runs each loop
    in A and in B back to back (the order alternating from loop to loop and from round to
    round), so that the two times of a pair are taken within a second of each other and a
    drift of the machine's speed hits both alike.  ``{tag: [one dict per round: times,
    results, load]}``, the shape :func:`summarise` reads."""
    runs = {t: [] for t in checkouts}
    with tempfile.TemporaryDirectory() as tmp:
        kids = {t: LockstepChild(c, dict(spec, perturb=perturb_b) if t == "B" else spec,
                                 Path(tmp), t) for t, c in checkouts.items()}
        try:
            keys = {t: k.ready() for t, k in kids.items()}   # the warm-ups ran side by side
            order = list(keys["B"])
            if any(keys[t] != order for t in keys):
                raise SystemExit("the checkouts' loop sets differ: "
                                 + "; ".join(f"{t}: {len(v)} loops" for t, v in keys.items()))
            tags = list(checkouts)
            for rnd in range(rounds):
                load0 = os.getloadavg()
                got = {t: {"times": {}, "results": {}, "round": rnd} for t in tags}
                for i, key in enumerate(order):
                    for t in (tags if (i + rnd) % 2 == 0 else tags[::-1]):
                        a = kids[t].run(key)
                        got[t]["times"][key] = {"K": a["K"], "wall": [a["wall"]],
                                                "cpu": [a["cpu"]]}
                        got[t]["results"][key] = a["results"]
                for t in tags:
                    got[t]["load"] = [load0, os.getloadavg()]
                    runs[t].append(got[t])
                    s = summarise([got[t]])
                    print(f"round {rnd} {t}: " + ", ".join(
                        f"K={K} median {v['wall_median_of_loop_medians_s'] * 1e3:.1f} ms"
                        for K, v in s.items()) + f" (load {got[t]['load'][1][0]:.2f})",
                        flush=True)
        finally:
            for k in kids.values():
                k.close()
    return runs


def paired_ratios(ra: list[dict], rb: list[dict]) -> dict:
    """Per K: the median over loops of each loop's median over rounds of the ratio A / B of
    its CPU times in one round (a pair taken back to back), the range over loops, and the same
    median per method (``by_method``; a loop's key is ``situation/method``)."""
    per: dict = {}
    for a, b in zip(ra, rb):
        for key, ta in a["times"].items():
            tb = b["times"].get(key)
            if tb is not None:
                per.setdefault(key, (ta["K"], []))[1].append(ta["cpu"][0] / tb["cpu"][0])
    out = {}
    for K in sorted({k for k, _ in per.values()}):
        med = {key: float(np.median(r)) for key, (k, r) in per.items() if k == K}
        methods: dict = {}
        for key, v in med.items():
            methods.setdefault(key.rsplit("/", 1)[-1], []).append(v)
        out[str(K)] = {"median": float(np.median(list(med.values()))), "min": min(med.values()),
                       "max": max(med.values()), "loops": len(med),
                       "by_method": {m: float(np.median(v)) for m, v in methods.items()}}
    return out


def read_dumps(folder: Path) -> dict:
    """{loop key: (K, instructions)} from callgrind's per-loop dumps (``desc: Trigger: dump
    K<K>~key`` and ``totals: N``) in ``folder``."""
    out = {}
    for f in folder.glob("cg.*"):
        text = f.read_text(errors="replace")
        name = next((ln.split("dump ", 1)[1] for ln in text.splitlines()
                     if ln.startswith("desc: Trigger: dump ")), None)
        total = next((int(ln.split()[1]) for ln in text.splitlines()
                      if ln.startswith("totals:")), None)
        if name is not None and total is not None:
            K, key = name.split("~", 1)
            out[key] = (int(K.lstrip("K")), total)
    return out


def instruction_summary(counts: dict) -> dict:
    """Per K: loops, median over loops and sum of the instructions of each loop."""
    out = {}
    for K in sorted({k for k, _ in counts.values()}):
        v = np.array([n for k, n in counts.values() if k == K], float)
        out[str(K)] = {"loops": int(v.size), "median": float(np.median(v)),
                       "sum": float(v.sum())}
    return out


def time_sweep_cli(checkout: Path, samples: int) -> dict:
    """``aimpc sweep --samples S --seed 0 --backend bnb --workers 2`` as a command: wall time
    with start-up."""
    env = dict(os.environ, PYTHONPATH=str(checkout), OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "aimpc_drake.cli", "sweep", "--samples",
                            str(samples), "--seed", "0", "--backend", "bnb", "--workers", "2",
                            "--no-plots", "--out", str(Path(tmp) / "sw")], env=env, cwd=tmp,
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise SystemExit(f"sweep for {checkout} failed:\n{r.stderr[-3000:]}")
    loops = len(SWEEP_METHODS) * samples
    return {"loops": loops, "wall_s": wall, "loops_per_hour": 3600 * loops / wall,
            "load": [load0, os.getloadavg()]}


def _commit(checkout: Path) -> str:
    """The checkout's git commit (short), with "+changes" if its tree differs from it."""
    try:
        sha = subprocess.run(["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(checkout), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "not a git checkout"
    return sha + (" +changes" if dirty else "")


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def is_series(leaf: str) -> bool:
    """A leaf of a per-step series (the trajectory, the estimates' history), not an outcome,
    status or metric."""
    return leaf.startswith("trajectory") or "_history" in leaf


def compare_results(ra: dict, rb: dict, tol: float) -> dict:
    """Every leaf of every loop's result in B against A; per class (``metrics``: outcomes,
    statuses, metrics; ``series``: the per-step series) the leaves compared, the differences
    beyond ``tol`` and the largest relative difference (relative to max(1, |a|, |b|))."""
    diffs, n = [], 0
    cls = {c: {"leaves": 0, "differences": 0, "max_rel": 0.0, "non_numeric_differences": 0}
           for c in ("metrics", "series")}
    for key in sorted(set(ra) | set(rb)):
        a, b = ra.get(key), rb.get(key)
        if a is None or b is None:
            diffs.append({"loop": key, "what": "missing in " + ("A" if a is None else "B")})
            continue
        for leaf in sorted(set(a) | set(b)):
            n += 1
            c = cls["series" if is_series(leaf) else "metrics"]
            c["leaves"] += 1
            if leaf not in a or leaf not in b:
                c["differences"] += 1
                c["non_numeric_differences"] += 1
                diffs.append({"loop": key, "leaf": leaf,
                              "what": "only in " + ("B" if leaf not in a else "A")})
                continue
            x, y = a[leaf], b[leaf]
            if _num(x) and _num(y):
                if math.isnan(x) and math.isnan(y):
                    continue
                d = abs(x - y) / max(1.0, abs(x), abs(y))
                c["max_rel"] = max(c["max_rel"], d) if d == d else math.inf
                if not d <= tol:
                    c["differences"] += 1
                    diffs.append({"loop": key, "leaf": leaf, "a": x, "b": y})
            elif x != y:
                c["differences"] += 1
                c["non_numeric_differences"] += 1
                diffs.append({"loop": key, "leaf": leaf, "a": x, "b": y})
    diffs.sort(key=lambda d: is_series(d.get("leaf", "")))   # outcomes and metrics first
    return {"leaves_compared": n, "differences": len(diffs), "by_class": cls,
            "list": diffs[:200]}


def summarise(runs: list[dict]) -> dict:
    """Per K: median over loops of per-loop medians; median and p95 over all runs."""
    per = {}
    for r in runs:
        for key, t in r["times"].items():
            e = per.setdefault(key, {"K": t["K"], "wall": [], "cpu": []})
            e["wall"] += t["wall"]
            e["cpu"] += t["cpu"]
    out = {}
    for K in sorted({e["K"] for e in per.values()}):
        es = [e for e in per.values() if e["K"] == K]
        row = {"loops": len(es), "timed_runs": sum(len(e["wall"]) for e in es)}
        for what in ("wall", "cpu"):
            allv = np.concatenate([e[what] for e in es])
            row[f"{what}_median_of_loop_medians_s"] = float(np.median(
                [np.median(e[what]) for e in es]))
            # Each loop's fastest run: the loop's cost with the least interference (a VM whose
            # speed drifts between rounds slows some runs, never speeds one up).
            row[f"{what}_median_of_loop_minima_s"] = float(np.median(
                [np.min(e[what]) for e in es]))
            row[f"{what}_median_s"] = float(np.median(allv))
            row[f"{what}_p95_s"] = float(np.percentile(allv, 95))
            row[f"{what}_sum_s"] = float(allv.sum())
        out[str(K)] = row
    return out


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["--serve"]:
        serve(json.loads(Path(argv[1]).read_text()))
        return 0
    if argv[:1] == ["--child"]:
        spec = json.loads(Path(argv[1]).read_text())
        out = sweep_child(spec) if spec.get("sweep") else child(spec)
        Path(argv[2]).write_text(json.dumps(out))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--a", type=Path, default=None, help="checkout A (the reference)")
    ap.add_argument("--b", type=Path, default=HERE.parents[1], help="checkout B (default: this "
                    "script's checkout)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--random1", type=int, default=5)
    ap.add_argument("--random3", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2027)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--perturb-b", type=float, default=0.0, metavar="EPS",
                    help="B's loops start with the ego's initial speed moved by EPS m/s: with "
                    "--a and --b the same checkout, how far a round-off-sized difference "
                    "travels through the closed loop (default 0)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--no-timing", action="store_true", help="skip the timed A/B rounds")
    ap.add_argument("--instructions", action="store_true",
                    help="count each timed loop's instructions under valgrind's callgrind "
                         "(one pass per checkout; deterministic, unlike the times)")
    ap.add_argument("--sweep", action="store_true")
    ap.add_argument("--sweep-samples", type=int, default=120)
    ap.add_argument("--sweep-rounds", type=int, default=2)
    ap.add_argument("--sweep-parts", default="cli,local2,dask2",
                    help="comma-separated: cli (the command), local2, dask2 (the executors)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("results/throughput"))
    args = ap.parse_args(argv)
    if args.quick:
        args.rounds, args.random1, args.random3 = 1, 1, 0
        args.sweep_samples = min(args.sweep_samples, 10)
        args.sweep_rounds = 1
    for name in ("rounds", "random1", "random3", "sweep_samples", "sweep_rounds"):
        v = getattr(args, name)
        if v < (1 if name in ("rounds", "sweep_samples", "sweep_rounds") else 0):
            ap.error(f"--{name.replace('_', '-')} {v}: too small")
    parts = [x for x in args.sweep_parts.split(",") if x]
    if not parts or any(x not in ("cli", "local2", "dask2") for x in parts):
        ap.error(f"--sweep-parts {args.sweep_parts!r}: a comma-separated subset of "
                 "cli, local2, dask2")
    if args.instructions and not (shutil.which("valgrind") and shutil.which("callgrind_control")):
        ap.error("--instructions: needs valgrind and callgrind_control on the PATH")
    checkouts = {"A": args.a, "B": args.b} if args.a is not None else {"B": args.b}
    for tag, c in checkouts.items():
        if not (c / "aimpc_drake" / "__init__.py").is_file():
            ap.error(f"--{tag.lower()} {c}: not a checkout (no aimpc_drake/__init__.py)")
    checkouts = {t: c.resolve() for t, c in checkouts.items()}
    spec = {"random1": args.random1, "random3": args.random3, "seed": args.seed,
            "methods": list(METHODS), "reps": 1}
    doc = {"command": " ".join(["python", "analysis/throughput.py", *argv]),
           "checkouts": {t: f"{c} ({_commit(c)})" for t, c in checkouts.items()}, "spec": spec,
           "cpu_count": os.cpu_count(), "uptime_before": os.getloadavg()}
    runs = {t: [] for t in checkouts}

    def save():
        """Write what is measured so far (after every phase: a long run keeps its parts)."""
        doc["uptime_after"] = os.getloadavg()
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "throughput.json").write_text(json.dumps(
            {**doc, "runs": {t: [{k: v for k, v in r.items() if k != "results"} for r in rs]
                             for t, rs in runs.items()}}, indent=1))
        (args.out / "throughput.txt").write_text(report(doc) + "\n")

    if not args.no_timing:
        runs = lockstep(checkouts, spec, args.rounds, args.perturb_b)
        doc["summary"] = {t: summarise(rs) for t, rs in runs.items()}
        doc["loads"] = {t: [r["load"] for r in rs] for t, rs in runs.items()}
        if "A" in runs:
            sa, sb = doc["summary"]["A"], doc["summary"]["B"]
            doc["ratio_A_over_B"] = {
                K: {k: sa[K][k] / sb[K][k] for k in sa[K] if k.endswith("_s")} for K in sa}
            # The ratio of each round's medians (A and B of one round ran back to back).
            doc["ratio_per_round"] = {
                K: [summarise([a])[K]["cpu_median_of_loop_medians_s"]
                    / summarise([b])[K]["cpu_median_of_loop_medians_s"]
                    for a, b in zip(runs["A"], runs["B"])] for K in sa}
            doc["paired_ratio_A_over_B"] = paired_ratios(runs["A"], runs["B"])
            doc["equality"] = compare_results(runs["A"][0]["results"], runs["B"][0]["results"],
                                              args.tol)
        # every round of a checkout must reproduce its own results exactly
        doc["self_consistent"] = {t: all(r["results"] == rs[0]["results"] for r in rs)
                                  for t, rs in runs.items()}
        save()
    if args.profile:
        doc["profile"] = {t: run_child(c, dict(spec, reps=1, profile=True))["profile"]
                          for t, c in checkouts.items()}
        save()
    if args.instructions:
        # Both checkouts at once (a count does not depend on the machine's load).
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(len(checkouts)) as pool:
            futs = {t: pool.submit(run_child, c, dict(spec, reps=1, instructions=True))
                    for t, c in checkouts.items()}
            got = {t: f.result() for t, f in futs.items()}
        counts = {t: g["instructions"] for t, g in got.items()}
        # The instrumented pass must compute what a native pass computes: valgrind's virtual
        # CPU makes BLAS pick other kernels, so the leaves agree to round-off, within --tol.
        doc["instructions_vs_native"] = {}
        for t, c in checkouts.items():
            e = compare_results(got[t]["results"], run_child(c, dict(spec, reps=1))["results"],
                                args.tol)
            doc["instructions_vs_native"][t] = {
                "leaves": e["leaves_compared"], "beyond_tol": e["differences"],
                "max_rel": max((v["max_rel"] for v in e["by_class"].values()), default=0.0)}
        doc["instructions"] = {t: instruction_summary(v) for t, v in counts.items()}
        doc["instructions_per_loop"] = counts
        save()
    if args.sweep:   # interleaved like the loops: command A, B, A, B; executors alike
        executors = [x for x in ("local2", "dask2") if x in parts]
        sw = {t: {"cli": [], "executors": {ex: [] for ex in executors}} for t in checkouts}
        for _ in range(args.sweep_rounds):
            for t, c in checkouts.items():
                if "cli" in parts:
                    sw[t]["cli"].append(time_sweep_cli(c, args.sweep_samples))
            for ex in executors:
                for t, c in checkouts.items():
                    r = run_child(c, {"sweep": True, "executor": ex,
                                      "samples": args.sweep_samples})
                    sw[t]["executors"][ex].append(r)
        doc["sweep"] = sw
    save()
    print(report(doc))
    return 0


def report(doc: dict) -> str:
    lines = [f"command: {doc['command']}", f"load average before/after: "
             f"{doc['uptime_before'][0]:.2f} / {doc['uptime_after'][0]:.2f}"]
    for t, c in doc["checkouts"].items():
        lines.append(f"{t}: {c}")
    if "summary" in doc:
        lines.append("| K | checkout | loops | runs | wall median [ms] | wall p95 | CPU median "
                     "[ms] | CPU p95 |")
        lines.append("|---|---|---|---|---|---|---|---|")
        for t, s in doc["summary"].items():
            for K, v in s.items():
                lines.append(f"| {K} | {t} | {v['loops']} | {v['timed_runs']} | "
                             f"{v['wall_median_of_loop_medians_s'] * 1e3:.1f} | "
                             f"{v['wall_p95_s'] * 1e3:.1f} | "
                             f"{v['cpu_median_of_loop_medians_s'] * 1e3:.1f} | "
                             f"{v['cpu_p95_s'] * 1e3:.1f} |")
        for K, r in doc.get("ratio_A_over_B", {}).items():
            rounds = doc.get("ratio_per_round", {}).get(K, [])
            lines.append(f"K = {K}: A / B wall {r['wall_median_of_loop_medians_s']:.2f}x, "
                         f"CPU {r['cpu_median_of_loop_medians_s']:.2f}x (medians of loop "
                         f"medians); total wall {r['wall_sum_s']:.2f}x; CPU of each loop's "
                         f"fastest run {r.get('cpu_median_of_loop_minima_s', math.nan):.2f}x"
                         + (f"; per round {min(rounds):.2f}-{max(rounds):.2f}x" if rounds
                            else ""))
            pr = doc.get("paired_ratio_A_over_B", {}).get(K)
            if pr:
                lines.append(f"K = {K}: A / B of the pairs run back to back (CPU; per loop the "
                             f"median over rounds): median over loops {pr['median']:.2f}x, "
                             f"loops {pr['min']:.2f}-{pr['max']:.2f}x; per method "
                             + ", ".join(f"{m} {v:.2f}x" for m, v in pr["by_method"].items()))
        if "equality" in doc:
            e = doc["equality"]
            lines.append(f"equality B vs A: {e['leaves_compared']} leaves, "
                         f"{e['differences']} differences")
            for c, v in e.get("by_class", {}).items():
                lines.append(f"  {c}: {v['leaves']} leaves, {v['differences']} beyond the "
                             f"tolerance ({v['non_numeric_differences']} not numeric), largest "
                             f"relative difference {v['max_rel']:.3g}")
            for d in e["list"][:20]:
                lines.append(f"  {d}")
        lines.append(f"each checkout reproduces itself across rounds: {doc['self_consistent']}")
    for t, p in doc.get("profile", {}).items():
        lines.append(f"profile {t} (one warm pass, {p['total_s']:.2f} s under cProfile):")
        for g, v in p["groups_s"].items():
            lines.append(f"  {g}: {v:.3f} s ({100 * v / p['total_s']:.1f} %)")
    ins = doc.get("instructions", {})
    for t, v in ins.items():
        for K, r in v.items():
            lines.append(f"instructions {t}, K = {K}: {r['loops']} loops, median "
                         f"{r['median'] / 1e6:.1f} M per loop, sum {r['sum'] / 1e9:.2f} G")
    if ins:
        for t, e in doc.get("instructions_vs_native", {}).items():
            lines.append(f"instrumented pass {t} against a native pass: {e['beyond_tol']} of "
                         f"{e['leaves']} leaves beyond the tolerance, largest relative "
                         f"difference {e['max_rel']:.3g}")
    if "A" in ins and "B" in ins:
        for K in ins["A"]:
            if K in ins["B"]:
                lines.append(f"instructions K = {K}: A / B {ins['A'][K]['median'] / ins['B'][K]['median']:.2f}x "
                             f"(medians), {ins['A'][K]['sum'] / ins['B'][K]['sum']:.2f}x (sums)")
    for t, s in doc.get("sweep", {}).items():
        for c in s["cli"]:
            lines.append(f"sweep {t}: {c['loops']} loops in {c['wall_s']:.1f} s = "
                         f"{c['loops_per_hour']:.0f} loops/h (load {c['load'][1][0]:.2f})")
        for ex, ms in s["executors"].items():
            for m in ms:
                lines.append(f"  {ex}: steady {60 * m['runs_per_min_steady']:.0f} loops/h, "
                             f"run in worker {m['mean_run_s_in_worker'] * 1e3:.0f} ms wall, "
                             f"{m['cpu_s_per_run_in_worker'] * 1e3:.0f} ms CPU; CPU per row "
                             f"{m['cpu_s_per_row_steady'] * 1e3:.0f} ms (two free cores: "
                             f"{2 * 3600 / m['cpu_s_per_row_steady']:.0f} loops/h); overhead "
                             f"per run "
                             f"{100 * m['overhead_per_run']:.1f} % (wall), "
                             f"{100 * m['cpu_overhead_per_run']:.1f} % (CPU) "
                             f"(load {m['load_after'][0]:.2f})")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
