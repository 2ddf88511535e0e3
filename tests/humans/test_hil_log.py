"""The reader of the authors' human-in-the-loop logs: layouts, placeholders, time base, lanes,
one-line errors; over the vendored subset always, over the whole shared data set if present."""

import os
from pathlib import Path

import numpy as np
import pytest

from aimpc_drake.humans.hil_log import LAYOUTS, TICK_S, find_logs, read_log
from tests.helpers import REPO_ROOT

VENDORED = REPO_ROOT / "tests" / "data" / "hil"


def shared_hil() -> Path | None:
    """The full data set: $AIMPC_HIL_LOGS, or ``shared/data/hil`` beside the clone (CI copies
    shared/ to ``../shared``) or one level further up (a worktree)."""
    env = os.environ.get("AIMPC_HIL_LOGS")
    cands = ([Path(env)] if env else []) + [REPO_ROOT.parent / "shared" / "data" / "hil",
                                            REPO_ROOT.parent.parent / "shared" / "data" / "hil"]
    return next((c for c in cands if (c / "expt4").is_dir()), None)


def test_vendored_subset_has_every_layout_and_the_licence():
    found = find_logs(VENDORED)
    layouts = {read_log(f).layout.n_fields for fs in found.values() for f in fs}
    assert layouts == set(LAYOUTS)
    assert "MIT License" in (VENDORED / "LICENSE").read_text()


def test_expt4_log_fields_time_base_and_lanes():
    log = read_log(VENDORED / "expt4" / "ae1.txt")
    assert log.experiment == "expt4" and log.alpha_meaning == ("proximity", "acceleration")
    assert log.layout.n_fields == 27 and log.n_placeholder == 6
    # the first row after the placeholders, as written by the authors' logger
    assert log.rows[log.first_row, 14] == pytest.approx(log.nv[0, 0])
    assert log.tick_rows[0] == log.first_row
    # ticks: one per new NV state, 0.05 s apart; the NV travels v dt per tick
    assert np.allclose(np.diff(log.t), TICK_S)
    ds = np.diff(log.nv[:, 0])
    vm = 0.5 * (log.nv[1:, 1] + log.nv[:-1, 1])
    assert np.median(ds / (vm * TICK_S)) == pytest.approx(1.0, abs=0.01)
    # rows per tick: states repeat on 1-4 rows
    reps = np.diff(np.append(log.tick_rows, log.rows.shape[0]))
    assert reps.min() >= 1 and 1.5 < reps.mean() < 4
    # this project's lanes: ego starts in lane 0 (the truck's), the NV drives in lane 1
    assert abs(log.ego[0, 3]) < 0.3 and np.all(np.abs(log.nv_l - 1.0) < 0.3)
    assert log.truck_s == pytest.approx(50.0063)
    # the acceleration carries the sign of the speed change
    dv = np.gradient(log.nv[:, 1])
    assert np.all(log.nv[dv < 0, 2] <= 0) and np.all(log.nv[dv > 0, 2] >= 0)
    # the logged weights start at 50/50 and sum to the authors' scale of 100
    assert np.allclose(log.alphas.sum(axis=1), 100.0, atol=1e-3)
    with pytest.raises(ValueError):
        log.nv[0, 0] = 1.0  # read-only


def test_expt1_has_no_nv_acceleration_column_and_derives_it():
    log = read_log(VENDORED / "expt1" / "ae2.txt")
    assert log.layout.nv_fields == "svl" and log.alphas is None
    assert np.allclose(log.nv[:, 2], np.gradient(log.nv[:, 1], TICK_S))


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ("1 2 3\n", "3 fields; the known layouts"),
    ("0.1 0.1 0.1 1 0.1 11111 " + "1 " * 7 + "11111 150 0 1 11111 150\n" + "1 2\n",
     "row 2 has 2 fields"),
    ("1 2 3 4 5 11111 " + "1 " * 7 + "11112 3 4 1 11111 50\n", "expected the separator 11111"),
    ("0.1 0.1 0.1 1 0.1 11111 " + "1 " * 7 + "11111 150 0 1 11111 150\n", "placeholders"),
    ("1 2 x 4\n", "'x' is not a number"),
])
def test_bad_files_give_one_line_errors(tmp_path, text, match):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(ValueError, match=match) as exc:
        read_log(f)
    assert "\n" not in str(exc.value)


def test_find_logs_in_a_checkout_layout_and_errors(tmp_path):
    data = tmp_path / "src" / "expt4" / "data"
    data.mkdir(parents=True)
    (data / "ae1.txt").write_text((VENDORED / "expt4" / "ae1.txt").read_text())
    (data / "horizon.txt").write_text("1 2 3\n")
    assert find_logs(tmp_path) == {"expt4": [data / "ae1.txt"]}
    assert read_log(data / "ae1.txt").experiment == "expt4"
    with pytest.raises(ValueError, match="--experiments expt9: not under"):
        find_logs(tmp_path, ["expt9"])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no log files"):
        find_logs(empty)
    with pytest.raises(ValueError, match="no such file"):
        find_logs(tmp_path / "missing")


def test_every_shared_log_parses_with_its_layout():
    root = shared_hil()
    if root is None:
        pytest.skip("shared/data/hil not found beside the repository (set AIMPC_HIL_LOGS)")
    found = find_logs(root)
    assert set(found) == {"expt1", "expt2", "expt3", "expt4"}
    n = 0
    for exp, files in found.items():
        for f in files:
            log = read_log(f)
            n += 1
            width = len(f.read_text().split("\n", 1)[0].split())
            assert log.layout is LAYOUTS[width], f
            assert (log.alphas is not None) == (exp in ("expt3", "expt4")), f
            assert log.t.size >= 100, f
            ds = np.diff(log.nv[:, 0])
            vm = 0.5 * (log.nv[1:, 1] + log.nv[:-1, 1])
            fast = vm > 2.0
            assert np.median(ds[fast] / (vm[fast] * TICK_S)) == pytest.approx(1.0, abs=0.01), f
            assert log.truck_s is not None and 30 <= log.truck_s <= 90, f
    assert n == 135
