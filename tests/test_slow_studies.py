"""Slow studies, left out of the default run: `pytest -m slow`."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_fault_sweep_quick_has_no_collision(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / "fault_sweep.py"), "--quick",
                        "--json", "--out", str(tmp_path)], capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, r.stderr[-2000:]
    totals = json.loads(r.stdout)["totals"]
    assert totals["runs"] == totals["completed"] > 0
    assert totals["collisions"] == 0


@pytest.mark.slow
def test_sensitivity_quick_has_no_collision(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / "sensitivity.py"), "--quick",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = json.loads((tmp_path / "sensitivity.json").read_text())
    assert len(rows) == 7
    assert all("collision" not in row["counts"] for row in rows)
    # aiMPC merges in study B at every offset tried.
    b = next(row for row in rows if (row["study"], row["method"]) == ("B", "aimpc"))
    assert "unable" not in b["counts"]
