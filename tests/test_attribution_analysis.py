"""``analysis/attribution.py``: the paired counts, and the committed summary and the table of docs/attribution.md are
what the script makes from its runs.jsonl."""

import json

from tests.helpers import REPO_ROOT, analysis_module

mod = analysis_module("attribution")


def _rec(scenario, method, jerk, outcome="behind", pred=1.0, werr=0.1):
    return {"scenario": scenario, "method": method, "outcome": outcome, "merge_time_s": 4.0,
            "rms_jerk": jerk, "max_jerk": 2 * jerk, "hindrance_m": 0.0,
            "nv_cost_increase": 1.0, "min_gap_m": 1.0,
            "pred_pos": {"1.2": pred, "2.4": pred, "4.8": pred},
            "pred_speed": {"1.2": pred, "2.4": pred, "4.8": pred},
            "weight_error_mean": werr}


def test_paired_counts():
    runs = []
    for i, (ai, orc) in enumerate([(1.0, 1.0), (1.0, 2.0), (2.0, 1.0)]):
        runs += [_rec(f"R{i:02d}", "aimpc", ai), _rec(f"R{i:02d}", "oracle", orc, werr=0.0)]
    runs.append(_rec("R03", "aimpc", 5.0))     # incomplete scenario: left out of the pairs
    s = mod.summarise(runs)
    o = s["random"]["oracle"]
    assert s["n_random"] == 3 and o["runs"] == 3
    assert o["identical_to_aimpc"] == 1
    assert (o["jerkier_than_aimpc"], o["smoother_than_aimpc"]) == (1, 1)
    assert o["median_rms_jerk_minus_aimpc"] == 0.0
    assert "| oracle | 3 / 0 / 0 |" in mod.markdown(s)


def test_committed_summary_is_made_from_the_committed_runs():
    out = REPO_ROOT / "results" / "attribution"
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines() if line]
    assert (out / "summary.md").read_text() == mod.markdown(mod.summarise(runs))
    # every paper row and method present, and docs/attribution.md carries the random-scenario table
    assert {(r["scenario"], r["method"]) for r in runs} >= {
        (n, m) for n in mod.PAPER_ROWS for m in mod.ALL}
    page = (REPO_ROOT / "docs" / "attribution.md").read_text()
    for line in mod.markdown(mod.summarise(runs)).splitlines():
        if line.startswith("| oracle | ") or line.startswith("| cv | "):
            assert line in page
