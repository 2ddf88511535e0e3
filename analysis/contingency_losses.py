"""Where contingency loses to a baseline: the scenarios and what its ego does there.

Re-runs the scenarios where a baseline merges within the 8 s and ``contingency`` does not
(``--random`` indices of the K = 1 random study, each built by ``random_study.draw`` and run as
its ``run_one`` runs it; ``--sweep`` indices of the default sweep, each from its stored
``scenario_json`` with the sweep's per-step limit), with the ``contingency:`` scenario section
set by ``--set KEY=VALUE`` (e.g. ``shared_steps=1``, ``belief=fixed``).  Per run, one JSON line
in ``OUT/losses.jsonl``: merged, the NV's start relative to the ego (offset, speed difference),
the time the ego's lateral position first passes 0.1 lane, the range of the NV-ego gap over
1-4 s, how often the likeliest hypothesis changed, the step statuses; ``OUT/summary.md``: how
many merge and how many share the signature "NV starts behind and faster, the ego stays out of
its lane past 5.5 s with every step proven optimal".

    nice -n 10 python analysis/contingency_losses.py --out results/contingency_losses \\
        --random @results/contingency_cwins/random_losses.txt \\
        --sweep @results/contingency_cwins/sweep_losses.txt --set shared_steps=1
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import aimpc_drake  # noqa: F401  (first: one BLAS thread, as the package sets it)
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import random_study  # noqa: E402  (the study's own sampler)

ROOT = HERE.parent
SWEEP = ROOT / "results" / "sweep_default" / "rows.parquet"
RANDOM_SEED = 20261215  # the stored random study's seed (results/random_study)
LATE_S = 5.5  # [s] "stays out of the lane": first lateral motion after this (ramp end ~6.5 s)


def _indices(text: str | None) -> list[int]:
    if not text:
        return []
    text = Path(text[1:]).read_text() if text.startswith("@") else text
    return [int(x) for x in text.replace(",", " ").split()]


def _value(v: str):
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    if v.startswith("["):
        return tuple(float(x) for x in v.strip("[]").split(","))
    return v


def scenarios(random: list[int], sweep: list[int]):
    """(case, scenario, per-step limit) of each listed scenario."""
    from aimpc_drake.params import load_scenario, scenario_from_dict
    for i in random:
        sc = random_study.draw(RANDOM_SEED, i)
        yield (f"random:{i}", load_scenario("A").replace(
            initial={"ego_v0_m_s": sc["ego_speed"], "nv_v0_m_s": sc["nv_speed"],
                     "nv_offset_m": sc["nv_offset"]}, nv_mpc={"q": tuple(sc["nv_weights"])}),
               random_study.STEP_TIME_LIMIT_S)
    if sweep:
        import pyarrow.parquet as pq
        t = pq.read_table(SWEEP, columns=["index", "method", "scenario_json"]).to_pylist()
        js = {r["index"]: r["scenario_json"] for r in t}
        for i in sweep:
            yield f"sweep:{i}", scenario_from_dict(json.loads(js[i])), None


def run_case(case: str, sc, limit, overrides: dict) -> dict:
    from aimpc_drake.simulate import run_closed_loop
    sc = sc.replace(contingency=overrides) if overrides else sc
    r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False, time_limit_s=limit)
    t, e, n = r.t, r.ego, r.nv[0]
    moved = e[:, 3] > 0.1
    win = (t >= 1.0) & (t <= 4.0)
    gap = n[win, 0] - e[win, 0]
    p = np.array([s.belief for s in r.steps if s.belief])
    return {"case": case, "merged": bool(r.metrics.merged),
            "merge_position": r.metrics.merge_position,
            "nv_offset_m": float(n[0, 0] - e[0, 0]), "nv_dv_m_s": float(n[0, 1] - e[0, 1]),
            "t_lateral_s": float(t[np.argmax(moved)]) if moved.any() else None,
            "gap_1_4_m": [float(gap.min()), float(gap.max())],
            "lead_changes": int(np.sum(np.diff(np.argmax(p, 1)) != 0)) if len(p) > 1 else 0,
            "statuses": r.status_counts()}


def summary(recs: list[dict], overrides: dict) -> str:
    sig = [r for r in recs if not r["merged"] and r["nv_offset_m"] < 1.0 and r["nv_dv_m_s"] > 0
           and (r["t_lateral_s"] is None or r["t_lateral_s"] > LATE_S)
           and set(r["statuses"]) == {"optimal"}]
    return "\n".join([
        f"contingency {overrides or '(defaults)'} on {len(recs)} scenarios: merged "
        f"{sum(r['merged'] for r in recs)}",
        f"not merged with the signature (NV starts behind or beside, < 1 m ahead, and faster; "
        f"first lateral motion after {LATE_S} s; every step proven optimal): {len(sig)}",
        f"not merged otherwise: {sum(not r['merged'] for r in recs) - len(sig)}", ""])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--random", default=None, help="random-study indices (comma list or @FILE)")
    p.add_argument("--sweep", default=None, help="default-sweep indices (comma list or @FILE)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a key of the scenario's contingency section (repeatable)")
    a = p.parse_args(argv)
    try:
        overrides = {k: _value(v) for k, v in (s.split("=", 1) for s in a.set)}
        cases = list(scenarios(_indices(a.random), _indices(a.sweep)))
        if cases and overrides:
            cases[0][1].replace(contingency=overrides)   # validated before any run
    except ValueError as exc:
        p.error(str(exc))
    a.out.mkdir(parents=True, exist_ok=True)
    recs = []
    with open(a.out / "losses.jsonl", "w") as fh:
        for case, sc, limit in cases:
            rec = run_case(case, sc, limit, overrides)
            recs.append(rec)
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
    text = summary(recs, overrides)
    (a.out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
