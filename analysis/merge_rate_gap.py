"""Why aiMPC merges less often than the best baseline in the random safety study.

Reads a study's ``runs.jsonl`` (``analysis/random_study.py``), takes the scenarios where
``--baseline`` merges within the scenario's 8 s and aiMPC does not (and the reverse), and runs
aiMPC, the non-adaptive joint MIQP and the baseline again on them for ``--duration`` seconds
(everything else as in the study).  For each scenario it prints where the NV starts, how each
method merges (position, time) within the longer run, and the step statuses, so one can see
whether aiMPC merges later, not at all, or after a failed solve.

    nice -n 10 python analysis/merge_rate_gap.py results/random_study/runs.jsonl \
        --duration 16 --out results/merge_rate_gap
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

METHODS = ("aimpc", "nonadaptive")


def _scenario(rec: dict, duration: float):
    from aimpc_drake.params import load_scenario
    return load_scenario("A").replace(
        initial={"ego_v0_m_s": rec["ego_speed"], "nv_v0_m_s": rec["nv_speed"],
                 "nv_offset_m": rec["nv_offset"]},
        nv_mpc={"q": tuple(rec["nv_weights"])}, sim={"duration_s": duration})


def rerun(rec: dict, method: str, duration: float) -> dict:
    from aimpc_drake.safety_measures import safety_checks
    from aimpc_drake.simulate import run_closed_loop
    sc = _scenario(rec, duration)
    r = run_closed_loop(sc, method, backend="bnb", hindrance=False, time_limit_s=30.0)
    m = r.metrics
    chk = safety_checks(sc, r.t, r.ego, r.nv[0], r.command[:, 0])
    return {"merged": m.merged, "merge_position": m.merge_position,
            "merge_time_s": m.merge_time_s, "statuses": r.status_counts(),
            "safe": not (chk["collision"] or chk["ramp_overrun"] or chk["lane_band_intrusion"]
                         or chk["reversed"])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", type=Path)
    p.add_argument("--baseline", default="cv")
    p.add_argument("--duration", type=float, default=16.0)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    by = defaultdict(dict)
    for line in a.runs.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            by[r["i"]][r["method"]] = r
    common = [i for i in sorted(by) if {"aimpc", a.baseline} <= set(by[i])]
    lost = [i for i in common if by[i][a.baseline]["merged"] and not by[i]["aimpc"]["merged"]]
    won = [i for i in common if by[i]["aimpc"]["merged"] and not by[i][a.baseline]["merged"]]
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for kind, ids in (("baseline only", lost), ("aimpc only", won)):
        for i in ids:
            rec = by[i]["aimpc"]
            row = {"i": i, "kind": kind, "ego_speed": rec["ego_speed"],
                   "nv_speed": rec["nv_speed"], "nv_offset": rec["nv_offset"],
                   "nv_weights": rec["nv_weights"]}
            for meth in METHODS + (a.baseline,):
                row[meth] = rerun(rec, meth, a.duration)
            rows.append(row)
            print(json.dumps(row), file=sys.stderr)
    (a.out / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    lines = [f"{len(common)} scenarios; {a.baseline} merges within 8 s and aimpc does not: "
             f"{len(lost)}; the reverse: {len(won)}. Re-run for {a.duration:g} s:", "",
             f"| i | kind | ego / NV speed [m/s] | NV offset [m] | aimpc | nonadaptive "
             f"| {a.baseline} | aimpc steps |", "|---|---|---|---|---|---|---|---|"]

    def f(x):
        return (f"{x['merge_position']} {x['merge_time_s']:.2f} s" if x["merged"]
                else "no merge") + ("" if x["safe"] else " UNSAFE")

    for r in rows:
        st = ", ".join(f"{k} {v}" for k, v in r["aimpc"]["statuses"].items())
        lines.append(f"| {r['i']} | {r['kind']} | {r['ego_speed']} / {r['nv_speed']} "
                     f"| {r['nv_offset']} | {f(r['aimpc'])} | {f(r['nonadaptive'])} "
                     f"| {f(r[a.baseline])} | {st} |")
    late = Counter()
    for r in rows:
        if r["kind"] == "baseline only":
            late["merges later" if r["aimpc"]["merged"] else "no merge"] += 1
            late["NV behind and faster" if r["nv_offset"] < 0 and r["nv_speed"] > r["ego_speed"]
                 else "other start"] += 1
    lines += ["", "baseline-only scenarios: " + ", ".join(f"{k} {v}" for k, v in late.items())]
    (a.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
