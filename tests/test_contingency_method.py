"""The contingency method: its belief rule, its vocabulary, and its closed loop."""

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.formulations.contingency import H, ContingencyUpdate
from aimpc_drake.methods import METHODS, nv_prediction, parse_method
from aimpc_drake.params import ContingencyParams, load_scenario
from aimpc_drake.policy.contingency import belief_from_residuals, one_step_predictions
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.ego_controller import AimpcController, ControllerState

CP = ContingencyParams()


def test_belief_has_a_floor_sums_to_one_and_follows_the_residuals():
    p0 = belief_from_residuals(np.zeros((0, H)), CP)
    np.testing.assert_allclose(p0, [1 / 3] * 3)
    R = np.array([[0.9, 0.0, -1.2], [1.1, 0.1, -0.8], [0.7, -0.1, -1.0]])
    p = belief_from_residuals(R, CP)
    assert p.sum() == pytest.approx(1.0) and np.all(p >= CP.p_min - 1e-15)
    assert np.argmax(p) == 1 and p[1] > 0.8
    # No hypothesis is ruled out, however wrong.
    p_far = belief_from_residuals(np.array([[50.0, 0.0, 50.0]] * 3), CP)
    assert p_far[0] == pytest.approx(CP.p_min) and p_far[2] == pytest.approx(CP.p_min)
    # Only the last `window` rows count; rows with a NaN are skipped.
    old = np.array([[0.0, 5.0, 5.0]] * 4)
    np.testing.assert_allclose(belief_from_residuals(np.vstack([old, R]), CP), p)
    np.testing.assert_allclose(belief_from_residuals(
        np.vstack([R, [[np.nan, 0.0, 0.0]]]), ContingencyParams(window=4)), p)
    # A fixed belief is the prior, whatever the data.
    fixed = ContingencyParams(belief="fixed", prior=(0.6, 0.2, 0.2))
    np.testing.assert_allclose(belief_from_residuals(R, fixed),
                               CP.p_min + (1 - 3 * CP.p_min) * np.array([0.6, 0.2, 0.2]))


def test_contingency_params_are_validated():
    for bad in (dict(shared_steps=0), dict(belief="sometimes"), dict(prior=(1.0, 0.5, 0.0)),
                dict(sigma_a_m_s2=0.0), dict(window=0), dict(p_min=0.4),
                dict(indifferent_tau_s=-1.0), dict(contest_dv_m_s=-1.0)):
        with pytest.raises(ValueError, match="contingency"):
            ContingencyParams(**bad)


def test_one_step_predictions():
    N = 3
    traj = np.full((H, N + 1, 3), np.nan)
    traj[1] = [[0, 10, 0.0], [4, 10, 0.3], [8, 10, 0.2], [12, 10, 0.1]]
    traj[2] = [[0, 10, 0.0], [4, 10, 1.5], [8, 10, 1.0], [12, 10, 0.5]]
    u = np.where(np.isfinite(traj[:, 1:, 0]), 0.0, np.nan)
    up = ContingencyUpdate((None,) * H, np.full(H, 1 / 3), 0, u, traj, 1)
    assert np.isnan(one_step_predictions(up, None)[0])
    np.testing.assert_allclose(one_step_predictions(up, None)[1:], [0.3, 1.5])
    nope = ContingencyUpdate((None,) * H, np.full(H, 1 / 3), -1, u, traj, 1)
    assert np.all(np.isnan(one_step_predictions(nope, None)))


def test_method_vocabulary():
    assert "contingency" in METHODS
    assert parse_method("contingency") == ("aimpc", None)   # the estimator's weights
    assert nv_prediction("contingency") == "joint"


def test_residual_window_resets_when_no_prediction_and_keeps_its_length():
    ctrl = AimpcController.from_scenario(load_scenario("A"), method="contingency",
                                         backend="bnb")
    x_nv = np.array([[10.0, 12.0, 0.5]])
    s = ControllerState(hyp_target=0, hyp_pred=(0.0, 0.5, 2.0), residuals=())
    assert ctrl._residuals(s, x_nv, False) == ((0.5, 0.0, -1.5),)
    assert ctrl._residuals(s, x_nv, True) == ()           # a stand-in is no observation
    full = ControllerState(hyp_target=0, hyp_pred=(0.0, 0.5, 2.0),
                           residuals=((1.0, 1.0, 1.0),) * CP.window)
    assert len(ctrl._residuals(full, x_nv, False)) == CP.window
    assert ctrl._residuals(ControllerState(), x_nv, False) == ()


def test_closed_loop_records_the_belief_and_shares_the_first_input(capsys):
    sc = load_scenario("A").replace(sim={"duration_s": 2.0})
    r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False)
    assert len(r.steps) == 5
    for s in r.steps:
        assert s.status == "optimal" and "contingency bnb" in s.detail
        p = np.array(s.belief)
        assert p.shape == (H,) and p.sum() == pytest.approx(1.0) and p.min() >= CP.p_min - 1e-12
        ego = np.array(s.branch_plans)        # (H, N+1, 5): one first input, one next state
        assert ego.shape[0] == H
        np.testing.assert_allclose(ego[:, 1], np.broadcast_to(ego[0, 1], ego[:, 1].shape),
                                   atol=1e-7)
    assert len({s.belief for s in r.steps}) > 1       # the belief moves with the data
    d = r.to_json()
    assert [t["belief"] for t in d["trajectory"]] == [list(s.belief) for s in r.steps]
    assert "belief" not in run_closed_loop(sc, "cv", backend="bnb",
                                           hindrance=False).to_json()["trajectory"][0]


def test_cli_runs_contingency(capsys, tmp_path):
    rc = main(["run", "--scenario", "A", "--method", "contingency", "--backend", "bnb",
               "--duration", "0.8", "--json", "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["method"] == "contingency" and len(d["trajectory"][0]["belief"]) == H


@pytest.mark.slow
@pytest.mark.parametrize("scenario,driver", [
    ("A", None), ("B", None), ("C", None), ("gap", None), ("platoon", None),
    ("two_lanes", None), ("hil", None), ("A", "idm"), ("A", "aggressive")])
def test_every_scenario_and_driver_runs_safely(scenario, driver):
    sc = load_scenario(scenario)
    if driver is not None:
        sc = sc.replace(nv_driver={"model": driver})
    r = run_closed_loop(sc, "contingency", backend="bnb", hindrance=False)
    assert not r.metrics.collision and not r.metrics.ran_off_ramp
    assert all(len(s.belief) == H for s in r.steps)


# -- the scenario file's ``contingency`` section ----------------------------------------------

def test_contingency_section_of_a_scenario_file_reaches_the_controller(tmp_path):
    from aimpc_drake.params import scenario_from_dict
    from aimpc_drake.sweep.space import scenario_to_dict
    sc = scenario_from_dict({"contingency": {"belief": "fixed", "prior": [0.5, 0.25, 0.25],
                                             "shared_steps": 2}})
    assert sc.contingency == ContingencyParams(belief="fixed", prior=(0.5, 0.25, 0.25),
                                               shared_steps=2)
    ctrl = AimpcController.from_scenario(sc, method="contingency", backend="bnb")
    assert ctrl.contingency is sc.contingency and ctrl.miqp.shared_steps == 2
    # A non-default section round-trips; the default one writes no key (hashes unchanged).
    assert scenario_from_dict(scenario_to_dict(sc)).contingency == sc.contingency
    assert "contingency" not in scenario_to_dict(load_scenario("A"))


def test_fixed_belief_from_a_scenario_file_runs(tmp_path, capsys):
    f = tmp_path / "fixed.yaml"
    f.write_text("contingency:\n  belief: fixed\n  prior: [0.6, 0.2, 0.2]\n"
                 "sim: {duration_s: 0.8}\n")
    rc = main(["run", "--scenario", str(f), "--method", "contingency", "--backend", "bnb",
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    want = CP.p_min + (1 - 3 * CP.p_min) * np.array([0.6, 0.2, 0.2])
    assert len(d["trajectory"]) == 2
    for t in d["trajectory"]:
        np.testing.assert_allclose(t["belief"], want)


@pytest.mark.parametrize("body, needle", [
    ("contingency: {belief: sometimes}", "contingency.belief"),
    ("contingency: {prior: [1.0, 0.5]}", "contingency.prior"),
    ("contingency: {prior: fair}", "contingency.prior must be a list"),
    ("contingency: {window: 0}", "contingency.window"),
    ("contingency: {window: 2.5}", "contingency.window must be an integer"),
    ("contingency: {sigma_a_m_s2: .inf}", "contingency.sigma_a_m_s2"),
    ("contingency: {shared_steps: 16}", "at most the horizon ego_mpc.N = 15"),
    ("contingency: {branches: 4}", "unknown key(s) in 'contingency'"),
    ("contingency: 3", "section 'contingency' must be a mapping"),
])
def test_bad_contingency_section_exits_2_with_one_line(tmp_path, capsys, body, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(body + "\n")
    assert main(["run", "--scenario", str(f), "--method", "contingency"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_shared_steps_are_the_inputs_applied_before_the_nv_answer_is_measured():
    """The default ``shared_steps``: the first sample at which an NV's answer to a lane command
    given now has been acting for one NV period, the command showing once the ego's lateral
    position passes the aggressive driver's trigger (``nv_driver.aggr_commit_lanes``)."""
    import math

    from aimpc_drake.models import DiscreteModels
    from aimpc_drake.params import NvDriverParams
    sc = load_scenario("A")
    fine = DiscreteModels.build(sc.vehicle, 0.01)   # the ego's lateral model, u_l = 1 from rest
    x, t_seen = np.zeros(5), None
    for k in range(1, 300):
        x = fine.Ad @ x + fine.Bd @ np.array([0.0, 1.0])
        if x[3] > NvDriverParams().aggr_commit_lanes:
            t_seen = 0.01 * k
            break
    assert t_seen == pytest.approx(0.49, abs=0.01)
    assert CP.shared_steps == math.ceil((t_seen + sc.nv_mpc.dt_s) / sc.ego_mpc.dt_s)


def test_short_horizon_is_refused_for_contingency_only():
    """A horizon shorter than the shared steps is a contingency refusal, not a scenario error:
    the other methods run such a scenario."""
    from aimpc_drake.diagram import check_loop
    from aimpc_drake.params import scenario_from_dict
    sc = scenario_from_dict({"ego_mpc": {"N": 2}})
    assert check_loop(sc, "aimpc") is None
    with pytest.raises(ValueError, match="at most the horizon ego_mpc.N = 2"):
        check_loop(sc, "contingency")
