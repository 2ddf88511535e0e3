"""An NV that changes its nature (params.NvSwitch): validation, the trigger predicate, the
drivers' switch (state in the Context), the estimator's tracking options and change detector,
the tracking measures and the run's JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from aimpc_drake.cli import main
from aimpc_drake.formulations.imputation import (equivalent_weights, forward_nv_window,
                                                 impute_weights, nv_mpc_first_input,
                                                 observed_command)
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import (NvSwitch, Scenario, load_scenario, scenario_from_dict)
from aimpc_drake.policy.switching import bumper_gap, s_ref0_after, switch_due
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.sweep.space import scenario_to_dict
from aimpc_drake.systems.estimator import (CHANGE_DETECTED, KEPT_DEGENERATE, UPDATED,
                                           NvWeightEstimator)
from aimpc_drake.systems.nv_controller import NvNature, NvQcqpController
from aimpc_drake.systems.nv_idm import NvIdmDriver, rule_command
from aimpc_drake.tracking import change_alarms, tracking_delay, true_weights

from tests.helpers import REPO_ROOT, TEST_BACKEND, run_system

A = load_scenario("A")
EGO_FAR = np.array([-60.0, 10.0, 0.0, 0.0, 0.0])

BAD = [
    ({"nv_switch": {"trigger": "time"}}, "nv_switch changes nothing"),
    ({"nv_switch": {"trigger": "tomorrow", "q": [0, 0, 1]}}, "nv_switch.trigger = 'tomorrow'"),
    ({"nv_switch": {"trigger": "ego_crosses_line", "time_s": 3, "q": [0, 0, 1]}},
     "nv_switch.time_s is used only with trigger: time"),
    ({"nv_switch": {"trigger": "time", "gap_m": 3, "q": [0, 0, 1]}},
     "nv_switch.gap_m is used only with trigger: gap_below"),
    ({"nv_switch": {"q": [0, 0, 2]}}, "nv_switch.q = (0.0, 0.0, 2.0) is out of range"),
    ({"nv_switch": {"q": [0, 0, 1], "bogus": 1}}, "unknown key(s) in 'nv_switch': bogus"),
    ({"nv_switch": {"model": "replay"}}, "nv_switch.model = 'replay' is out of range"),
    ({"nv_model": "idm", "nv_switch": {"q": [0, 0, 1]}}, "only for an NV that stays qcqp"),
    ({"nv_model": "aggressive", "nv_switch": {"model": "idm"}},
     "allowed none for an NV driven by aggressive"),
    ({"nv_switch": {"nv_driver": {"idm_T_s": 1}}}, "only for an NV driven by idm or aggressive"),
    ({"nv_switch": {"model": "idm", "nv_driver": {"idm_T_s": -1}}},
     "nv_switch.nv_driver.idm_T_s = -1.0 is out of range"),
    ({"nv_switch": {"model": "idm", "nv_driver": {"period_s": 1}}},
     "unknown key(s) in 'nv_switch.nv_driver': period_s"),
    ({"nv_switch": {"time_s": "soon", "q": [0, 0, 1]}}, "nv_switch.time_s must be a number"),
    ({"nv_switch": {"v_ref_m_s": 99}}, "nv_switch.v_ref_m_s = 99.0 is out of range"),
    ({"nv_switch": {"time_s": -1, "q": [0, 0, 1]}}, "nv_switch.time_s = -1.0 is out of range"),
    ({"nv_switch": 3}, "nv_switch must be a mapping"),
    ({"nvs": [{"switch": {"model": "aggressive"}}, {"offset_m": -20}]},
     "nvs[0].switch.model = 'aggressive' is out of range: allowed none with K > 1"),
    ({"nvs": [{"switch": {"q": [1, 0, 0]}}], "nv_switch": {"q": [0, 1, 0]}},
     "nv_switch contradicts nvs[0].switch"),
    ({"nvs": [{}, {"offset_m": -20, "switch": {"trigger": "x", "q": [1, 0, 0]}}]},
     "nvs[1].switch.trigger = 'x' is out of range"),
    ({"nv_switch": {"model": "aggressive"}, "nv_driver": {"period_s": 0.3}},
     "nv_driver.period_s = 0.3 is out of range: allowed a divisor of dt"),
    ({"nv_driver": {"model": "replay", "replay_csv": "x.csv"}, "nv_switch": {"v_ref_m_s": 9}},
     "nv_switch = 'a switch' is out of range: allowed none for a replayed NV"),
    ({"estimator": {"change": "sometimes"}}, "estimator.change = 'sometimes'"),
    ({"estimator": {"forgetting": 0.0}}, "estimator.forgetting = 0.0 is out of range"),
    ({"estimator": {"change": "shrink", "r": 1}}, "estimator.r = 1 is out of range"),
    ({"estimator": {"change_ratio": 0.5}}, "estimator.change_ratio = 0.5"),
    ({"estimator": {"degenerate": "guess"}}, "estimator.degenerate = 'guess'"),
    ({"estimator": {"degenerate": "nearest"}}, "'hold' unless fit: receding"),
]


@pytest.mark.parametrize("data, needle", BAD, ids=[n for _, n in BAD])
def test_bad_switch_is_refused_with_one_line(data, needle):
    with pytest.raises(ValueError) as exc:
        scenario_from_dict(data)
    msg = str(exc.value)
    assert needle in msg and "\n" not in msg


def test_bad_switch_file_exits_2(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"nv_switch": {"trigger": "soon", "q": [0, 0, 1]}}))
    assert main(["run", "--scenario", str(f), "--json"]) == 2
    err = capsys.readouterr().err
    assert "nv_switch.trigger" in err and "Traceback" not in err


def test_switches_load_per_nv_and_round_trip():
    sc = scenario_from_dict({"nv_switch": {"time_s": 2.0, "q": [0, 0, 1]}})
    assert sc.nvs[0].switch == NvSwitch(time_s=2.0, q=(0.0, 0.0, 1.0))
    k2 = scenario_from_dict({"nvs": [
        {"q": [0, 1, 0], "switch": {"trigger": "gap_below", "gap_m": 5, "q": [1, 0, 0]}},
        {"offset_m": -20, "switch": {"trigger": "ego_crosses_line", "v_ref_m_s": 12}}]})
    assert k2.nvs[1].switch.v_ref_m_s == 12.0
    idm = scenario_from_dict({"nv_model": "idm", "nv_switch": {
        "trigger": "ego_crosses_line", "model": "aggressive", "nv_driver": {"idm_T_s": 0.5}}})
    for s in (sc, k2, idm, A):
        assert scenario_from_dict(scenario_to_dict(s)) == s
    assert "nv_switch" not in scenario_to_dict(A)   # no key without a switch
    # --nv-weights (Scenario.replace) keeps NV 1's switch
    assert k2.replace(nv_mpc={"q": (1.0, 0.0, 0.0)}).nvs[0].switch == k2.nvs[0].switch


def test_switch_predicate_known_answers():
    veh, road = A.vehicle, A.road
    nv = np.array([10.0, 12.0, 0.0])
    t_sw = NvSwitch(trigger="time", time_s=2.0, q=(0, 0, 1))
    assert not switch_due(t_sw, 1.6, nv, EGO_FAR, veh, road)
    assert switch_due(t_sw, 2.0, nv, EGO_FAR, veh, road)
    line = NvSwitch(trigger="ego_crosses_line", q=(0, 0, 1))
    l_in = 0.5 - 0.5 * veh.width_m / road.lane_width_m
    ego = np.array([0.0, 10.0, 0.0, l_in - 1e-6, 0.0])
    assert not switch_due(line, 0.0, nv, ego, veh, road)
    assert switch_due(line, 0.0, nv, ego + [0, 0, 0, 2e-6, 0], veh, road)
    gap = NvSwitch(trigger="gap_below", gap_m=5.0, q=(0, 0, 1))
    ego = np.array([19.6, 10.0, 0.0, 0.0, 0.0])        # 9.6 - 4.5 = 5.1 m
    assert bumper_gap(nv, ego, veh) == pytest.approx(5.1)
    assert not switch_due(gap, 0.0, nv, ego, veh, road)
    assert switch_due(gap, 0.0, nv, ego - [0.2, 0, 0, 0, 0], veh, road)
    assert not switch_due(gap, 0.0, nv, ego * np.nan, veh, road)   # no event on NaN
    # the reference position stays continuous when v_ref changes at t = 3
    s0 = s_ref0_after(5.0, 16.0, 12.0, 3.0)
    assert 5.0 + 16.0 * 3.0 == pytest.approx(s0 + 12.0 * 3.0)


def test_qcqp_nv_switches_weights_at_its_update_and_keeps_it_in_the_context():
    sw = NvSwitch(trigger="time", time_s=0.8, q=(0.0, 0.0, 1.0))
    sc = A.replace(nv_mpc={"q": (0.0, 1.0, 0.0)}, nv_switch=sw)
    ctrl = NvQcqpController.from_scenario(sc)
    x = np.array([0.0, 10.0, 0.0])
    before = run_system(ctrl, {"nv_state": x, "ego_state": EGO_FAR}, t_end=0.4)
    n = NvNature(ctrl.GetOutputPort("nv_nature").Eval(before))
    assert (n.switched, tuple(np.array([n.q_s, n.q_v, n.q_a]))) == (0.0, (0.0, 1.0, 0.0))
    after = run_system(ctrl, {"nv_state": x, "ego_state": EGO_FAR}, t_end=0.81)
    n = NvNature(ctrl.GetOutputPort("nv_nature").Eval(after))
    assert n.switched == 1.0 and n.t_switch_s == pytest.approx(0.8)
    assert [n.q_s, n.q_v, n.q_a] == [0.0, 0.0, 1.0]
    # the command at 0.8 is the new nature's: the same QCQP with q = (0, 0, 1) from x at 0.8
    ref = NvQcqpController.from_scenario(A.replace(nv_mpc={"q": (0.0, 0.0, 1.0)}))
    u_ref = ref.qcqp.solve(x, 0.8, EGO_FAR, s_ref0=0.0).u0
    assert ctrl.GetOutputPort("u").Eval(after)[0] == pytest.approx(u_ref, abs=1e-6)
    # a fresh context starts unswitched: nothing is kept in the system
    assert NvNature(ctrl.GetOutputPort("nv_nature").Eval(
        ctrl.CreateDefaultContext())).switched == 0.0


def test_idm_turns_aggressive_when_the_gap_closes():
    sw = NvSwitch(trigger="gap_below", gap_m=6.0, model="aggressive")
    sc = A.replace(nv_driver={"model": "idm"}, nv_switch=sw)
    drv = NvIdmDriver.from_scenario(sc)
    x = np.array([0.0, 12.0, 0.0])
    ego = np.array([10.0, 12.0, 0.0, 0.2, 0.0])   # 5.5 m ahead, moving out of its lane
    ctx = run_system(drv, {"nv_state": x, "ego_state": ego}, t_end=0.0)
    nature = drv.GetOutputPort("nv_nature").Eval(ctx)
    assert nature[4] == 1.0 and nature[5] == 0.0
    u_aggr, _ = rule_command(sc.vehicle, sc.road, sc.nv_driver, sc.nvs[0].v_ref, True, x, ego)
    u_idm, _ = rule_command(sc.vehicle, sc.road, sc.nv_driver, sc.nvs[0].v_ref, False, x, ego)
    assert u_aggr > u_idm + 0.5     # contests the cut-in
    assert drv.GetOutputPort("u").Eval(ctx)[0] == pytest.approx(u_aggr)
    ctx = run_system(drv, {"nv_state": x, "ego_state": EGO_FAR}, t_end=0.0)
    assert drv.GetOutputPort("nv_nature").Eval(ctx)[4] == 0.0


def _receding_nv(alphas, x0=(0.0, 10.0, 0.0), steps=12, switch_at=None):
    """States of an NV driven by its receding-horizon MPC (the estimator's model), weights
    alphas[0], then alphas[1] from step ``switch_at`` on; the ego far away."""
    sc = Scenario()
    m = DiscreteModels.build(sc.vehicle, sc.dt_s)
    x = np.asarray(x0, float)
    xs = [x]
    for k in range(steps):
        a = alphas[1] if switch_at is not None and k >= switch_at else alphas[0]
        u = nv_mpc_first_input(x, k * sc.dt_s, a, sc.vehicle, sc.dt_s, sc.nv_mpc.T,
                               sc.nvs[0].v_ref, x0[0], EGO_FAR)
        x = m.Ad_nv @ x + m.Bd_nv.ravel() * u
        xs.append(x)
    return np.array(xs)


def _feed(est, xs):
    from pydrake.systems.analysis import Simulator
    ctx = est.CreateDefaultContext()
    sim = Simulator(est, ctx)
    sim.Initialize()
    out = []
    for k, x in enumerate(xs):
        est.GetInputPort("nv_state").FixValue(ctx, x)
        est.GetInputPort("ego_state").FixValue(ctx, EGO_FAR)
        sim.AdvanceTo((k + 1) * Scenario().dt_s)
        out.append((np.array(est.GetOutputPort("alpha").Eval(ctx)),
                    np.array(est.GetOutputPort("estimator_status").Eval(ctx))))
    return out


def test_change_detector_shrinks_the_window_and_tracks_a_switch():
    q0, q1 = np.array([0.2, 0.3, 0.5]), np.array([0.6, 0.2, 0.2])
    x0 = (-5.0, 14.0, 0.0)
    xs = _receding_nv((q0, q1), x0=x0, switch_at=6)
    sc = Scenario().replace(estimator={"fit": "receding", "change": "shrink"})
    out = _feed(NvWeightEstimator.from_scenario(sc), xs)
    codes = [int(s[0]) for _, s in out]
    # update k uses samples 0..k; the first post-switch command u(6) is seen at k = 7
    assert codes[7] == CHANGE_DETECTED and CHANGE_DETECTED not in codes[:7] + codes[8:]
    assert out[7][1][1] == 2          # the window keeps the newest step (2 samples)
    assert out[7][1][3] > 0.5         # the statistic: |u_pred - u_obs| [m/s^2]
    np.testing.assert_allclose(out[6][0], q0, atol=1e-6)    # exact before
    np.testing.assert_allclose(out[8][0], q1, atol=1e-6)    # 2 post-switch steps: exact
    assert out[8][1][1] == 3 and [int(s[1]) for _, s in out[9:]] == [4] * (len(out) - 9)
    # restart: the window fills to r + 1 = 4 samples again first
    sc = Scenario().replace(estimator={"fit": "receding", "change": "restart"})
    out = _feed(NvWeightEstimator.from_scenario(sc), xs)
    assert int(out[7][1][0]) == CHANGE_DETECTED and int(out[8][1][0]) == 0
    np.testing.assert_allclose(out[9][0], q1, atol=1e-6)
    # no switch, no alarm
    out = _feed(NvWeightEstimator.from_scenario(sc), _receding_nv((q0, q0), x0=x0))
    assert CHANGE_DETECTED not in [int(s[0]) for _, s in out]


def _nv_from(q, x0, s_ref0, steps=3):
    """An NV's receding-horizon states from x0 with weights q and reference s_ref0 + v_ref t."""
    sc = Scenario()
    m = DiscreteModels.build(sc.vehicle, sc.dt_s)
    x = np.asarray(x0, float)
    xs = [x]
    for k in range(steps):
        u = nv_mpc_first_input(x, k * sc.dt_s, q, sc.vehicle, sc.dt_s, sc.nv_mpc.T,
                               sc.nvs[0].v_ref, s_ref0, EGO_FAR)
        x = m.Ad_nv @ x + m.Bd_nv.ravel() * u
        xs.append(x)
    return np.array(xs)


def test_equivalent_set_is_a_point_off_the_bounds_and_wide_on_them():
    sc = Scenario()
    t = np.arange(4) * sc.dt_s
    args = (sc.vehicle, sc.dt_s, sc.nvs[0].v_ref, 0.0, np.tile(EGO_FAR, (4, 1)))
    # an NV 6 m/s below its reference speed: a pure-speed driver accelerates on the line
    # m v + b at every step, and so does a mixed one: the data cannot tell them apart
    on = equivalent_weights(_nv_from((0, 1, 0), (0, 10, 0), 0.0), t, (0, 1, 0), *args,
                            T=sc.nv_mpc.T)
    assert (on.steps, on.on_bound) == (3, 3) and on.extent() > 0.9
    assert on.distance((0, 1, 0)) == pytest.approx(0, abs=1e-9)
    assert on.distance((0.5, 0.5, 0)) == pytest.approx(0, abs=1e-9)
    # a mixed NV that leaves the bound on its third step: its weights are pinned
    q = (0.2, 0.3, 0.5)
    off = equivalent_weights(_nv_from(q, (0, 10, 0), 0.0), t, q, *args, T=sc.nv_mpc.T)
    assert off.on_bound == 2 and off.extent() < 1e-3
    assert off.distance(q) == pytest.approx(0, abs=1e-9)
    assert off.distance((1 / 3, 1 / 3, 1 / 3)) == pytest.approx(1 / 6, abs=1e-6)
    # a window the weights do not explain (other data) is left out step by step
    bad = equivalent_weights(_nv_from((0, 0, 1), (0, 10, 0), 0.0), t, q, *args, T=sc.nv_mpc.T)
    assert bad.steps < 3 and bad.skipped == 3 - bad.steps


def test_degenerate_nearest_moves_to_weights_that_explain_the_window():
    xs = _nv_from((1, 0, 0), (-40.0, 10.0, 0.0), 0.0, steps=5)
    sc = Scenario()
    cmds = [observed_command(xs[j], xs[j + 1], sc.vehicle, sc.dt_s) for j in range(5)]

    def pred(alpha, j):
        return nv_mpc_first_input(xs[j], j * sc.dt_s, alpha, sc.vehicle, sc.dt_s,
                                  sc.nv_mpc.T, sc.nvs[0].v_ref, -40.0 - 0.0, EGO_FAR)

    out = {}
    for mode in ("hold", "nearest"):
        est = NvWeightEstimator.from_scenario(sc.replace(
            estimator={"fit": "receding", "degenerate": mode, "alpha0": (0.0, 0.0, 1.0)}))
        out[mode] = _feed(est, xs)
    # (the estimator fixes the NV's reference by its first sample: s_ref0 = -40)
    assert int(out["hold"][4][1][0]) == KEPT_DEGENERATE
    np.testing.assert_allclose(out["hold"][4][0], (0, 0, 1))
    a = out["nearest"][4][0]
    assert int(out["nearest"][4][1][0]) == KEPT_DEGENERATE and np.abs(a - (0, 0, 1)).max() > 0.05
    assert max(abs(pred(a, j) - cmds[j]) for j in range(1, 4)) < 1e-6
    assert max(abs(pred((0, 0, 1), j) - cmds[j]) for j in range(1, 4)) > 0.1


def test_forgetting_one_is_the_papers_fit_and_discounting_keeps_exact_windows_exact():
    sc = Scenario()
    truth = (0.2, 0.3, 0.5)
    X, _ = forward_nv_window((5.0, 10.0, 0.0), 0.0, truth, sc.vehicle, sc.dt_s, 6,
                             sc.nvs[0].v_ref, 5.0)
    t = np.arange(7) * sc.dt_s
    base = impute_weights(X, t, sc.vehicle, sc.dt_s, sc.nvs[0].v_ref, 5.0)
    same = impute_weights(X, t, sc.vehicle, sc.dt_s, sc.nvs[0].v_ref, 5.0, forgetting=1.0)
    assert np.array_equal(base.alpha, same.alpha) and base.residual == same.residual
    disc = impute_weights(X, t, sc.vehicle, sc.dt_s, sc.nvs[0].v_ref, 5.0, forgetting=0.5)
    np.testing.assert_allclose(disc.alpha, truth, atol=1e-8)
    # a window whose older half is of another nature: discounting pulls the fit to the newer
    X2, _ = forward_nv_window(X[3], 3 * sc.dt_s, (0.0, 0.0, 1.0), sc.vehicle, sc.dt_s, 3,
                              sc.nvs[0].v_ref, 5.0)
    mix = np.vstack([X[:4], X2[1:]])
    err = [np.abs(impute_weights(mix, t, sc.vehicle, sc.dt_s, sc.nvs[0].v_ref, 5.0,
                                 forgetting=lam).alpha - [0, 0, 1]).max() for lam in (1.0, 0.1)]
    assert err[1] < err[0]


def test_tracking_measures_known_answers():
    t = np.arange(6) * 0.4
    w = true_weights(t, (0, 1, 0), (0, 0, 1), 0.8)
    assert w[:2].tolist() == [[0, 1, 0]] * 2 and w[2:].tolist() == [[0, 0, 1]] * 4
    alpha = np.array([[0, 1, 0], [0, 1, 0], [0, 1, 0], [0, .5, .5], [0, .05, .95], [0, 0, 1]])
    assert tracking_delay(t, alpha, 0.8, (0, 0, 1)) == pytest.approx(0.8)
    assert tracking_delay(t, alpha, 0.8, (1, 0, 0)) is None
    status = np.array([[1, 4, 0, 0]] * 6, float)
    status[1, 0] = status[3, 0] = 6
    assert change_alarms(t, status, 0.8) == {"steps": 6, "alarms": 2, "false_alarms": 1,
                                             "first_alarm_delay_s": pytest.approx(0.4)}
    assert change_alarms(t, status, None)["false_alarms"] == 2


@pytest.fixture(scope="module")
def switching_file():
    """The documented example (docs/scenario-file.md): NV 1 (0, 1, 0) -> (0, 0, 1) at 2 s."""
    return REPO_ROOT / "docs" / "switching-example.yaml"


def test_run_json_shows_the_switch_and_the_detected_change(switching_file, capsys):
    assert main(["run", "--scenario", str(switching_file), "--backend", TEST_BACKEND,
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    tr = d["nvs"][0]["tracking"]
    sw = tr["switch"]
    assert sw["switched"] and sw["time_s"] == pytest.approx(2.0)
    assert sw["before"]["q"] == [0.0, 1.0, 0.0] and sw["after"]["q"] == [0.0, 0.0, 1.0]
    assert d["nvs"][0]["estimator_status_counts"].get("CHANGE_DETECTED", 0) >= 1
    assert tr["change_alarms"]["false_alarms"] == 0
    assert tr["change_alarms"]["first_alarm_delay_s"] == pytest.approx(0.4)
    # detected at the first update that sees a new command, exact from 2 post-switch steps
    assert tr["tracking_delay_s"] == pytest.approx(0.8)
    # never longer than the delay to the new weights; here the same
    assert tr["tracking_delay_equivalent_s"] == pytest.approx(0.8)
    assert tr["true_weights"][5] == [0.0, 1.0, 0.0] and tr["true_weights"][6] == [0, 0, 1]
    assert 2 in tr["window_samples"]          # the window shrank
    assert not d["collision"]


def test_oracle_tracking_feeds_the_true_weights_one_period_late(switching_file):
    sc = load_scenario(switching_file)
    r = run_closed_loop(sc, "oracle-tracking", backend=TEST_BACKEND, hindrance=False)
    truth = true_weights(r.plan_t - sc.dt_s, (0, 1, 0), (0, 0, 1), 2.0)
    np.testing.assert_allclose(r.plan_alpha[:, 0], truth, atol=0)
    assert r.tracking(0)["tracking_delay_s"] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="oracle-tracking: needs QCQP NV drivers"):
        run_closed_loop(sc.replace(nv_driver={"model": "idm"}, nv_switch=None),
                        "oracle-tracking", backend=TEST_BACKEND)


def test_k2_weight_switch_of_nv2_runs_and_is_reported():
    sc = load_scenario("platoon").replace(sim={"duration_s": 3.2})
    nvs = list(sc.nvs)
    import dataclasses
    nvs[1] = dataclasses.replace(nvs[1], switch=NvSwitch(time_s=1.2, q=(1.0, 0.0, 0.0)))
    sc = dataclasses.replace(sc, nvs=tuple(nvs))
    r = run_closed_loop(sc, "aimpc", backend=TEST_BACKEND, hindrance=False)
    tr = [r.tracking(i) for i in range(r.n_nv)]
    assert len(tr) == len(nvs) and tr[0]["switch"] is None
    assert tr[1]["switch"]["switched"] and tr[1]["switch"]["time_s"] == pytest.approx(1.2)
    assert not r.metrics.collision


def test_sumo_refuses_a_switch():
    from aimpc_drake.diagram import SumoNv, check_loop
    sc = A.replace(nv_switch=NvSwitch(time_s=1.0, q=(0.0, 0.0, 1.0)))
    with pytest.raises(ValueError, match="nv_switch is not supported with SUMO"):
        check_loop(sc, "aimpc", SumoNv("krauss"))
    with pytest.raises(ValueError, match="oracle-tracking: needs QCQP NV drivers"):
        check_loop(A, "oracle-tracking", SumoNv("krauss"))


def test_run_summary_prints_the_switch(switching_file, capsys, tmp_path):
    assert main(["run", "--scenario", str(switching_file), "--backend", TEST_BACKEND,
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert ("NV 1: switched at t = 2.00 s on time, (0, 1, 0) -> (0, 0, 1); estimate within 0.1 "
            "after 0.80 s (of weights that plan alike: 0.80 s); CHANGE_DETECTED 1 (before the "
            "switch 0)") in out
