"""`aimpc run --impute-csv` writes what `aimpc impute` reads; `aimpc impute` names its windows as
`aimpc run --json` names the estimator's steps, says which it held, and warns about the
keep-out."""

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.formulations.imputation import (CSV_COLUMNS, ESTIMATE_STATUSES, estimate_status,
                                                 impute_csv, write_observation_csv)
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.estimator import STATUS_NAMES

from tests.helpers import TEST_BACKEND

A = load_scenario("A")
DURATION_S = 4.0


@pytest.fixture(scope="module")
def run_a():
    return run_closed_loop(A, "aimpc", backend=TEST_BACKEND, time_limit_s=10.0,
                           duration_s=DURATION_S, hindrance=False)


def test_status_names_are_the_estimators():
    assert ESTIMATE_STATUSES == STATUS_NAMES
    assert [estimate_status(s, h) for s, h in (("ok", False), ("ok", True), ("degenerate", False),
                                               ("solver_failed", False), ("failed", True))] == [
        "UPDATED", "HIGH_RESIDUAL", "KEPT_DEGENERATE", "KEPT_SOLVER_FAILED", "KEPT_SOLVER_FAILED"]


def test_run_writes_the_csv_that_run_observed(tmp_path, capsys, run_a):
    path = tmp_path / "a.csv"
    assert main(["run", "--scenario", "A", "--method", "aimpc", "--backend", TEST_BACKEND,
                 "--time-limit", "10", "--duration", str(DURATION_S), "--impute-csv", str(path),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["impute_csv"] == str(path)
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS)
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    t, nv, ego = run_a.observations()
    nv = nv[0]
    assert rows.shape == (int(DURATION_S / A.dt_s) + 1, 7)
    np.testing.assert_allclose(rows[:, 0], A.dt_s * np.arange(rows.shape[0]), atol=1e-9)
    np.testing.assert_array_equal(rows, np.column_stack([t, nv, ego[:, [0, 1, 3]]]))


def test_impute_of_the_run_csv_gives_the_estimators_estimates(tmp_path, run_a):
    """The round trip: the offline fit of the written file reproduces, window by window, the
    online estimator's alpha and status (same windows, keep-out and reference)."""
    t, nv, ego = run_a.observations()
    path = write_observation_csv(tmp_path / "a.csv", t, nv[0], ego)
    out = impute_csv(path, dt=A.dt_s, v_ref=A.nvs[0].v_ref, window=A.estimator.r)
    assert out["keepout_in_fit"] is True
    hist = np.array(out["alpha_history"])
    logged = {round(float(tk), 6): (a, int(st[0]))
              for tk, a, st in zip(run_a.alpha_t, run_a.alpha[0], run_a.estimator_status[0])}
    assert len(hist) == len(run_a.observations()[0]) - A.estimator.r
    # A logger sample at t_k+1 shows the state before the updates at t_k+1: the estimate of
    # the window ending at t_k.
    compared = 0
    for row, status in zip(hist, out["status_history"]):
        later = round(row[0] + A.dt_s, 6)
        if later in logged:
            alpha, code = logged[later]
            np.testing.assert_allclose(row[1:], alpha, atol=1e-9)
            assert status == STATUS_NAMES[code]
            compared += 1
    assert compared == len(hist) - 1
    assert {"UPDATED", "KEPT_DEGENERATE"} <= set(out["status_history"])


def test_impute_text_names_held_windows_and_warns_about_the_keep_out(tmp_path, capsys, run_a):
    t, nv, ego = run_a.observations()
    nv = nv[0]
    with_ego = write_observation_csv(tmp_path / "ego.csv", t, nv, ego)
    without = write_observation_csv(tmp_path / "nv.csv", t, nv)
    args = ["--dt", str(A.dt_s), "--v-ref", str(A.nvs[0].v_ref)]
    assert main(["impute", str(with_ego), *args, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert main(["impute", str(with_ego), *args]) == 0
    cap = capsys.readouterr()
    text, err = cap.out, cap.err
    rows = [line for line in text.splitlines() if line.startswith("t = ")]
    assert len(rows) == len(d["status_history"])
    for line, status in zip(rows, d["status_history"]):
        assert f"  {status}" in line
        assert ("held, this window was not fitted" in line) == status.startswith("KEPT_")
    n_near = sum(bool(x) for x in d["keepout_near_history"])
    # The warnings: in the JSON's list, and on stderr (not in stdout's table) in text mode.
    assert n_near > 0 and len(d["warnings"]) == 1
    assert "came near the NV's keep-out" in d["warnings"][0]
    assert f"aimpc: warning: {d['warnings'][0]}" in err and "warning" not in text
    assert "not in the fit" not in err
    assert main(["impute", str(without), *args, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["warnings"]) == 1 and d["warnings"][0].startswith("no ego_s,ego_v,ego_l")
    assert main(["impute", str(without), *args]) == 0
    cap = capsys.readouterr()
    assert "aimpc: warning: no ego_s,ego_v,ego_l columns" in cap.err
    assert "warning" not in cap.out


def test_impute_csv_option_errors_are_one_line(tmp_path, capsys):
    for bad in (str(tmp_path / "a.txt"), str(tmp_path)):
        assert main(["run", "--scenario", "A", "--duration", "0.4", "--impute-csv", bad]) == 2
        err = capsys.readouterr().err
        assert "--impute-csv" in err and "Traceback" not in err
