"""analysis/compare_runs.py: an outcome that differs fails, value changes are reported."""

import json

from tests.helpers import analysis_module


def _write(path, runs):
    path.write_text("".join(json.dumps(r) + "\n" for r in runs))
    return path


def test_outcome_change_fails_and_value_change_is_measured(tmp_path, capsys):
    mod = analysis_module("compare_runs")
    run = {"i": 0, "method": "aimpc", "merged": True, "merge_position": "behind",
           "merge_time_s": 4.0, "collision": False, "statuses": ["optimal"], "min_gap_m": 3.0}
    old = _write(tmp_path / "old.jsonl", [run, {**run, "i": 1}])
    moved = _write(tmp_path / "moved.jsonl", [{**run, "min_gap_m": 3.25}, {**run, "i": 1}])
    assert mod.main([str(old), str(moved)]) == 0
    assert "min_gap_m: max change 0.25" in capsys.readouterr().out
    flipped = _write(tmp_path / "flipped.jsonl", [run, {**run, "i": 1, "merged": False}])
    assert mod.main([str(old), str(flipped)]) == 1
    assert "merged: 1 differ [(1, 'aimpc')]" in capsys.readouterr().out
    fewer = _write(tmp_path / "fewer.jsonl", [run])
    assert mod.main([str(old), str(fewer)]) == 1
    disjoint = _write(tmp_path / "disjoint.jsonl", [{**run, "i": 7}])
    assert mod.main([str(old), str(disjoint)]) == 1
    assert "no run in both" in capsys.readouterr().out
