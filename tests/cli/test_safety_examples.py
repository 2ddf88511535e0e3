"""Four commands a user would try, through the CLI: the way out at the ramp end, the
continuous-time spacing, no reversing, bad first observations.  Each asserts on keys of
`aimpc run --json` what the safety rows and the safe stop guarantee (docs/safety.md): not off
the ramp, merging after one dropped observation, no bumper overlap in the NV's lane, v >= 0 at
the samples."""

from __future__ import annotations

import json

from aimpc_drake.cli import main

# No wall-clock limit per step: the outcome must not depend on the machine's load.
COMMON = ["--backend", "bnb", "--time-limit", "600", "--json"]


def _run(capsys, *args: str) -> dict:
    assert main(["run", *args, *COMMON]) == 0
    return json.loads(capsys.readouterr().out)


def test_way_out_no_run_off_the_ramp_end(capsys):
    d = _run(capsys, "--scenario", "A", "--method", "aimpc", "--ego-speed", "23.42",
             "--nv-speed", "24.42", "--nv-offset", "-1.73", "--nv-weights", "0.1808,0.6275,0.1917")
    assert not d["ran_off_ramp"] and not d["collision"]


def test_bad_first_observation_one_drop_still_merges(capsys):
    """Only step 0 (no observation, no plan yet to predict from) is a fallback; every later
    step is solved, and the run merges on the same side as the fault-free run (tests/
    test_safety.py checks the merge time for every method, kind and step of the fault)."""
    free = _run(capsys, "--scenario", "B", "--method", "aimpc")
    d = _run(capsys, "--scenario", "B", "--method", "aimpc", "--fault", "obs_drop:0.1:338")
    counts = d["solver_status_counts"]
    assert counts.get("optimal", 0) == len(d["trajectory"]) - 1, counts
    assert d["merged"] and d["merge_position"] == free["merge_position"]
    assert not d["collision"]


def test_continuous_spacing_no_bumper_overlap_in_the_nv_lane(capsys):
    d = _run(capsys, "--scenario", "A", "--method", "cv", "--ego-speed", "5.16",
             "--nv-speed", "22.9", "--nv-offset", "-11.52", "--nv-weights", "0.5728,0.0,0.4272")
    assert d["min_gap_m"] > 0.0 and not d["collision"]


def test_no_reversing(capsys):
    d = _run(capsys, "--scenario", "A", "--method", "nonadaptive", "--ego-speed", "11.94",
             "--nv-speed", "22.38", "--nv-offset", "-11.77", "--nv-weights", "0.0,1.0,0.0")
    assert min(r["ego_v"] for r in d["trajectory"]) >= -1e-8
