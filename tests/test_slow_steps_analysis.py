"""``analysis/slow_steps.py``: it picks the slowest steps of a study's runs and, replaying one
closed loop, re-solves the program of exactly the step the loop solves there."""

import json

from tests.helpers import analysis_module

mod = analysis_module("slow_steps")


def test_slowest_steps_and_one_replayed_step(tmp_path):
    runs = [{"seed": 20261224, "i": 0, "method": "cv", "k": 2, "solve_ms": [3.0, 90.0, 1.0]},
            {"seed": 20261224, "i": 1, "method": "ca", "k": 3, "solve_ms": [40.0]},
            {"seed": 20261224, "i": 2, "method": "aimpc", "k": 2, "error": "x"}]
    (tmp_path / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in runs))
    picks = mod.slowest_steps(tmp_path / "runs.jsonl", 2)
    assert [(p["i"], p["step"], p["study_ms"]) for p in picks] == [(0, 1, 90.0), (1, 0, 40.0)]
    recs = mod.measure(picks[:1], repeat=1)
    r = recs[0]
    # the loop's own solve at that step gave the same status and cost as the re-solve
    assert r["same"] and r["n_solves"] == 20 and r["status"] == "optimal"
    assert r["qp"] >= r["nodes"] >= 1 and r["infeasible"] >= r["farkas"] + r["row"]
    assert "| 0 | cv | 2 | 1 | 90.0 |" in mod.table(recs)
