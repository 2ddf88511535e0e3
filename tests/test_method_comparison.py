"""analysis/method_comparison.py: a new method paired with a stored study's methods."""

import json

import pytest

from tests.helpers import analysis_module


def _rec(merged, **kw):
    return {"merged": merged, "merge_time_s": 3.0 if merged else None, "collision": False,
            "nv_collision": False, "ramp_overrun": False, "lane_band_intrusion": False,
            "reversed": False, "rms_jerk": None, "safe_stop": False, "solve_ms": None, **kw}


def test_pairing_counts_wins_losses_and_the_cv_gap():
    mod = analysis_module("method_comparison")
    by = {0: {"new": _rec(True), "aimpc": _rec(False), "cv": _rec(True)},
          1: {"new": _rec(True), "aimpc": _rec(False), "cv": _rec(True)},
          2: {"new": _rec(False, collision=True), "aimpc": _rec(True), "cv": _rec(False)},
          3: {"aimpc": _rec(True), "cv": _rec(True)}}   # not run by the new method: unpaired
    text = mod.table("random", by, ["new"])
    assert "over 3 scenarios: merged 2 (66.7 %" in text
    assert "collision 1," in text
    assert "| aimpc | 3 | 2 (66.7 %) | 1 (33.3 %) | 2 / 1 (p = 1) |" in text
    assert "| cv | 3 | 2 (66.7 %) | 2 (66.7 %) | 0 / 0 (p = –) |" in text
    assert "CV merges within 8 s and aiMPC does not: 2; new merges in 2 of them" in text


def test_runs_resume_and_refusals_are_recorded(tmp_path):
    mod = analysis_module("method_comparison")
    assert mod.main(["--methods", "oracle", "--studies", "drivers", "--n", "1",
                     "--out", str(tmp_path)]) == 0
    recs = [json.loads(x) for x in (tmp_path / "drivers" / "runs.jsonl").read_text().splitlines()]
    # The first driver key is an aggressive NV, which has no true weights: refused, recorded.
    assert len(recs) == 1 and "has none" in recs[0]["error"]
    assert mod.main(["--methods", "oracle", "--studies", "drivers", "--n", "1",
                     "--out", str(tmp_path)]) == 0
    assert len((tmp_path / "drivers" / "runs.jsonl").read_text().splitlines()) == 1


def test_indices_pick_scenarios_and_the_sweep_reruns_its_own():
    pytest.importorskip("pyarrow")  # the sweep's stored rows are Parquet ([sweep] extra)
    mod = analysis_module("method_comparison")
    js = mod.jobs("random", ["cv"], 500, indices=[7, 3, 99999])
    assert [j[1] for j in js] == [3, 7]          # listed and stored, in index order
    assert [j[1] for j in mod.jobs("random", ["cv"], 4)] == [0, 1, 2, 3]
    (sw,) = mod.jobs("sweep", ["contingency"], None, indices=[5])
    assert sw[1] == 5 and sw[3]["index"] == 5 and sw[3]["scenario"]["initial"]
    with pytest.raises(SystemExit) as e:
        mod.main(["--methods", "cv", "--studies", "random", "--indices", "1,x",
                  "--out", "/nonexistent"])
    assert e.value.code == 2
