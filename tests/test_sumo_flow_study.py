"""analysis/sumo_flow_study.py: its table from stored records (default) and its --quick run
(slow)."""

import json
import subprocess
import sys

import pytest

from tests.helpers import REPO_ROOT, analysis_module


def _rec(flow, seed, method, merged, t=None, ego_coll=0, headway=1.0):
    return {"flow": flow, "seed": seed, "method": method, "duration_s": 20.0, "merged": merged,
            "merge_time_s": t, "ramp_overrun": False, "reversed": False,
            "sumo_ego_collisions": ego_coll, "sumo_collisions": ego_coll, "cars_inserted": 50,
            "slot_changes": 1,
            "ssm": {"min_ttc_s": 3.0 + seed, "min_time_gap_s": 0.5 + seed},
            "observed": {"collision": False, "lane_band_intrusion": False,
                         "min_time_headway_s": headway},
            "statuses": {"optimal": 50}, "solve_ms_max": 10.0, "wall_s": 2.0}


def test_table_counts_merges_collisions_and_gaps(tmp_path):
    study = analysis_module("sumo_flow_study")
    recs = [_rec(400, 0, "aimpc", True, 2.0), _rec(400, 1, "aimpc", True, 4.0, headway=0.3),
            _rec(400, 2, "aimpc", False, ego_coll=2), _rec(800, 0, "cv", True, 3.0),
            {"flow": 800, "seed": 1, "method": "cv", "duration_s": 20.0, "error": "X: y"}]
    path = tmp_path / "runs.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in recs))
    t = study.table(path)
    assert "4 runs of 20 s (errors: 1)" in t
    row = next(line for line in t.splitlines() if line.startswith("| 400 | aimpc |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # 2 of 3 merged: Wilson 95 % interval 20.8-93.9 %; merge times 2 and 4 s
    assert cells[2] == "3" and cells[3] == "2 (66.7 %, 20.8-93.9)"
    assert cells[4] == "3.00 / 3.80"
    assert cells[5] == "1" and cells[6] == "2"          # runs with an ego collision; all
    assert cells[10:] == ["3.00", "0.50", "0.30"]       # smallest TTC, time gap, headway
    assert "400: 2 merges, 2 ego collisions" in t


@pytest.mark.slow
def test_quick_study_runs_every_flow_and_method(tmp_path):
    r = subprocess.run([sys.executable, str(REPO_ROOT / "analysis" / "sumo_flow_study.py"),
                        "--quick", "--out", str(tmp_path)], capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, r.stderr[-2000:]
    recs = [json.loads(x) for x in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert len(recs) == 12 and not any("error" in x for x in recs)
    assert sum(x["sumo_ego_collisions"] for x in recs) == 0
    assert (tmp_path / "table.md").read_text().count("\n| ") == 13   # header + 12 rows
