"""The attribution methods (``oracle``, ``fixed:QS,QV,QA``) and the per-run prediction and
weight errors."""

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.methods import fixed_weights, parse_method
from aimpc_drake.metrics import nv_prediction_error, weight_error
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.ego_controller import StepRecord

from tests.helpers import TEST_BACKEND

B = load_scenario("B")


def test_parse_method():
    assert parse_method("aimpc") == ("aimpc", None)
    kind, a = parse_method("nonadaptive")
    assert kind == "joint" and np.allclose(a, 1 / 3)
    assert parse_method("oracle") == ("joint", None)   # each NV's true weights: the scenario's
    np.testing.assert_allclose(fixed_weights("oracle", B), [B.nvs[0].q])
    np.testing.assert_allclose(fixed_weights("fixed:0,0,2", load_scenario("platoon")),
                               [[0, 0, 1]] * 3)
    assert fixed_weights("aimpc", B) is None and fixed_weights("cv", B) is None
    kind, a = parse_method("fixed:2,1,1")   # normalised to the simplex
    assert np.allclose(a, [0.5, 0.25, 0.25])
    for bad in ("fixed:1,2", "fixed:1,-1,1", "fixed:0,0,0", "fixed:a,b,c", "fixed:nan,1,1",
                "oracel", ""):
        with pytest.raises(ValueError, match="method"):
            parse_method(bad)


@pytest.mark.parametrize("method,alpha", [("oracle", B.nvs[0].q), ("fixed:0,0,1", (0, 0, 1))])
def test_fixed_weight_methods_feed_the_miqp_those_weights(method, alpha):
    run = run_closed_loop(B, method, backend=TEST_BACKEND, time_limit_s=10.0, duration_s=2.0)
    assert run.alpha.shape == (1, len(run.steps), 3)
    np.testing.assert_allclose(run.alpha[0], np.tile(alpha, (len(run.steps), 1)))
    out = run.to_json()["nvs"][0]
    q = np.asarray(B.nvs[0].q)
    assert out["weight_error"]["max"] == pytest.approx(np.max(np.abs(np.asarray(alpha) - q)))
    # Steps at 0.0, 0.4, 0.8 s have t_k + 1.2 s within the 2 s run; 2.4 s is beyond it.
    assert out["nv_prediction_error"]["1.2"]["n"] == 3
    assert out["nv_prediction_error"]["2.4"]["n"] == 0


def test_oracle_predicts_b_better_than_wrong_fixed_weights():
    err = {}
    for m in ("oracle", "fixed:1,0,0"):
        run = run_closed_loop(B, m, backend=TEST_BACKEND, time_limit_s=10.0, duration_s=4.0)
        err[m] = run.to_json()["nvs"][0]["nv_prediction_error"]["2.4"]["position_m"]["mean_abs"]
    # B's NV only damps its acceleration (q = (0, 0, 1)); a position-tracking model
    # mispredicts it.
    assert err["oracle"] < 0.5 * err["fixed:1,0,0"]


def _record(t, plan):
    return StepRecord(t, "optimal", "bnb", "optimal", 0.0, 0, 0.0, (0.0, 0.0),
                      nv_plan=(tuple(map(tuple, plan)),))


def test_prediction_error_against_the_log():
    dt = 0.4
    t = np.arange(0, 8.0001, 0.05)
    nv = np.column_stack([10 * t, np.full_like(t, 10.0), np.zeros_like(t)])
    steps = []
    for k in range(20):
        tk = k * dt
        tp = tk + dt * np.arange(16)
        plan = np.column_stack([10 * tp + 1.0, np.full(16, 10.5), np.zeros(16)])
        steps.append(_record(tk, plan))
    steps.append(StepRecord(8.0, "fallback_safe_stop", "none", "infeasible", 0.0, 0, 0.0,
                            (0.0, 0.0)))   # no plan: skipped
    pe = nv_prediction_error(steps, t, nv, dt)
    assert pe["1.2"]["n"] == 18 and pe["2.4"]["n"] == 15 and pe["4.8"]["n"] == 9
    for h in ("1.2", "2.4", "4.8"):
        assert pe[h]["position_m"]["bias"] == pytest.approx(1.0)
        assert pe[h]["position_m"]["max_abs"] == pytest.approx(1.0)
        assert pe[h]["speed_m_s"]["mean_abs"] == pytest.approx(0.5)
    # A horizon beyond the plan (N = 15 steps = 6 s) is not compared.
    assert nv_prediction_error(steps, t, nv, dt, (6.4,))["6.4"]["n"] == 0


def test_weight_error():
    e = weight_error(np.array([[1 / 3, 1 / 3, 1 / 3], [0, 1, 0]]), (0, 1, 0))
    assert e["max"] == pytest.approx(2 / 3) and e["final"] == 0.0
    assert e["mean"] == pytest.approx(1 / 3)


def test_cli_json_has_prediction_and_weight_errors(capsys):
    rc = main(["run", "--scenario", "B", "--method", "fixed:0,0,1", "--duration", "2",
               "--backend", TEST_BACKEND, "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "fixed:0,0,1"
    assert set(out["nvs"][0]["nv_prediction_error"]) == {"1.2", "2.4", "4.8"}
    assert out["nvs"][0]["weight_error"]["max"] == pytest.approx(0.0)  # B's NV is (0, 0, 1)
    with pytest.raises(SystemExit) as exc:   # argparse's error: one line, status 2
        main(["run", "--method", "fixed:1,2", "--json"])
    assert exc.value.code == 2
    assert "fixed:QS,QV,QA" in capsys.readouterr().err
