"""``analysis/unmodelled_drivers.py``: settling time, paired counts, and the committed tables
(results/unmodelled_drivers, docs/drivers.md) are what the script makes from its runs.json."""

import json

import numpy as np
import pytest

from tests.helpers import REPO_ROOT, analysis_module

mod = analysis_module("unmodelled_drivers")


def test_settle_time():
    t = np.arange(6) * 0.4
    a = np.array([[1 / 3] * 3, [0, .5, .5], [0, .9, .1], [0, .97, .03], [0, 1, 0], [0, 1, 0]])
    assert mod.settle_time(t, a) == pytest.approx(1.2)   # within 0.05 of (0, 1, 0) from row 3
    assert mod.settle_time(t, np.tile([0, 1, 0], (6, 1))) == 0.0
    drifting = np.array([[0, x, 1 - x] for x in (0.1, 0.3, 0.5, 0.7, 0.9, 0.99)])
    assert mod.settle_time(t, drifting) is None          # only the last estimate is "settled"


def _rec(study, driver, method, off, merged, jerk, thw):
    return {"study": study, "driver": driver, "method": method, "offset_m": off,
            "outcome": "behind" if merged else "unable", "collision": False, "merged": merged,
            "min_gap_m": 1.0, "nv_hindrance_m": 0.0, "ego_rms_jerk": jerk,
            "safety": {"min_time_headway_s": thw, "max_drac_m_s2": 0.0, "ramp_margin_m": 10.0},
            "solver_status_counts": {"optimal": 20}}


def test_paired_table_counts():
    runs = [_rec("A", "idm", "aimpc", 0.0, True, 1.0, 0.3),
            _rec("A", "idm", "cv", 0.0, False, 2.0, 0.2),
            _rec("A", "idm", "aimpc", 5.0, True, 3.0, 0.1),
            _rec("A", "idm", "cv", 5.0, True, 2.0, None)]
    text = mod.tables([], runs)
    # 2 pairs; aiMPC merged where CV did not once; lower jerk once; THW compared where both exist.
    assert "| idm | cv | 2 | 1 / 0 | 1/2 | 1/1 |" in text
    assert "| idm | aimpc | 2/2 | 0 | 0 | 0.20 | 2 |" in text


def test_committed_tables_are_the_scripts_output():
    out = REPO_ROOT / "results" / "unmodelled_drivers"
    d = json.loads((out / "runs.json").read_text())
    text = mod.tables(d["paper_rows"], d["runs"])
    assert (out / "tables.md").read_text() == text
    assert len(d["runs"]) == 3 * 3 * len(d["offsets_m"]) * len(d["drivers"])
    assert not any(r["collision"] for r in d["runs"] + d["paper_rows"])
    assert text.rstrip() in (REPO_ROOT / "docs" / "drivers.md").read_text()
