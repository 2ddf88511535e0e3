"""NV drivers the ego did not model: IDM, aggressive gap-closing, replay (systems/nv_*.py)."""

import json
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from aimpc_drake.cli import main
from aimpc_drake.diagram import nv_driver_system
from aimpc_drake.params import NvDriverParams, load_scenario, scenario_from_dict
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.nv_aggressive import NvAggressiveDriver, contesting
from aimpc_drake.systems.nv_controller import NvQcqpController
from aimpc_drake.systems.nv_idm import NvIdmDriver, idm_acceleration
from aimpc_drake.systems.nv_replay import NvReplayDriver, read_recording

from tests.helpers import TEST_BACKEND

A = load_scenario("A")
P = NvDriverParams()


def _ports(system):
    ins = {system.get_input_port(i).get_name(): system.get_input_port(i).size()
           for i in range(system.num_input_ports())}
    outs = {system.get_output_port(i).get_name(): system.get_output_port(i).size()
            for i in range(system.num_output_ports())}
    return ins, outs


def _write_csv(path, t, s, v, a):
    with open(path, "w") as f:
        f.write("t,s,v,a\n")
        for row in zip(t, s, v, a):
            f.write(",".join(f"{x:.9g}" for x in row) + "\n")


@pytest.fixture(scope="module")
def recorded_csv(tmp_path_factory):
    """The QCQP NV's trajectory of study A under aiMPC, sampled at 0.05 s."""
    run = run_closed_loop(A, "aimpc", backend=TEST_BACKEND, hindrance=False)
    path = tmp_path_factory.mktemp("replay") / "nv.csv"
    _write_csv(path, run.t, run.nv[0][:, 0], run.nv[0][:, 1], run.nv[0][:, 2])
    return path, run


@pytest.mark.parametrize("model", ["idm", "aggressive", "replay"])
def test_driver_ports_match_the_qcqp_controller(model, recorded_csv):
    sc = A.replace(nv_driver={"model": model, "replay_csv": str(recorded_csv[0])})
    drv = nv_driver_system(sc)
    assert _ports(drv) == _ports(NvQcqpController.from_scenario(A))
    for i in range(drv.num_input_ports()):
        for o in range(drv.num_output_ports()):
            assert not drv.HasDirectFeedthrough(i, o)


def test_drivers_take_their_sections_and_a_settable_name(recorded_csv):
    """Built from the sections they read (no Scenario) they command what from_scenario's do,
    and two of them with their own names sit in one diagram."""
    sc = A.replace(nv_driver={"model": "aggressive", "replay_csv": str(recorded_csv[0])})
    nv, ego = [0.0, 14.0, 0.0], [8.0, 14.0, 0.0, 0.2, 0.3]
    veh, road, p = sc.vehicle, sc.road, sc.nv_driver
    for direct, helper in (
            (NvIdmDriver(veh, road, p, sc.nvs[0].v_ref, name="idm_a"),
             NvIdmDriver.from_scenario(sc)),
            (NvAggressiveDriver(veh, road, p, sc.nvs[0].v_ref, name="aggr_a"),
             NvAggressiveDriver.from_scenario(sc)),
            (NvReplayDriver(veh, road, p, name="replay_a"), NvReplayDriver.from_scenario(sc))):
        assert helper.get_name() == "nv_driver_1" and direct.get_name().endswith("_a")
        u_d, st_d = _driver_command(direct, nv, ego, t_end=0.3)
        u_h, st_h = _driver_command(helper, nv, ego, t_end=0.3)
        assert u_d == u_h and st_d[0] == st_h[0]
    # The aggressive and IDM commands differ here (a contested cut-in): the sections matter.
    assert (_driver_command(NvAggressiveDriver.from_scenario(sc), nv, ego)[0]
            > _driver_command(NvIdmDriver.from_scenario(sc), nv, ego)[0] + 1.0)
    b = DiagramBuilder()
    b.AddSystem(NvIdmDriver(veh, road, p, sc.nvs[0].v_ref, name="nv_1"))
    b.AddSystem(NvIdmDriver(veh, road, p, sc.nvs[0].v_ref, name="nv_2"))
    assert [s.get_name() for s in b.Build().GetSystems()] == ["nv_1", "nv_2"]


def test_idm_known_answers():
    # Free road: a at standstill, 0 at the desired speed, -a at twice... (1 - 2^4) a.
    assert idm_acceleration(0.0, 16.0, None, 0.0, P) == pytest.approx(P.idm_a_m_s2)
    assert idm_acceleration(16.0, 16.0, None, 0.0, P) == pytest.approx(0.0)
    assert idm_acceleration(32.0, 16.0, None, 0.0, P) == pytest.approx(-15 * P.idm_a_m_s2)
    # Equilibrium gap at equal speeds: s* / sqrt(1 - (v/v0)^delta) gives zero acceleration.
    v = 10.0
    s_star = P.idm_s0_m + v * P.idm_T_s
    g_eq = s_star / math.sqrt(1 - (v / 16.0) ** P.idm_delta)
    assert idm_acceleration(v, 16.0, g_eq, 0.0, P) == pytest.approx(0.0, abs=1e-12)
    # Closing on the leader brakes harder than at equal speeds; an overlap is -inf.
    assert idm_acceleration(v, 16.0, g_eq, 3.0, P) < -0.5
    assert idm_acceleration(v, 16.0, 0.0, 0.0, P) == -math.inf


def _driver_command(driver, x_nv, ego, t_end=0.0):
    sim = Simulator(driver)
    ctx = driver.GetMyContextFromRoot(sim.get_mutable_context())
    driver.GetInputPort("nv_state").FixValue(ctx, np.asarray(x_nv, float))
    driver.GetInputPort("ego_state").FixValue(ctx, np.asarray(ego, float))
    sim.Initialize()
    sim.AdvanceTo(t_end)
    return driver.GetOutputPort("u").Eval(ctx)[0], driver.GetOutputPort("nv_status").Eval(ctx)


def test_idm_follows_the_ego_only_when_it_is_in_its_lane_ahead():
    sc = A.replace(nv_driver={"model": "idm"})
    nv = [0.0, 14.0, 0.0]
    idm = NvIdmDriver.from_scenario
    u_free, st_free = _driver_command(idm(sc), nv, [10.0, 10.0, 0.0, 0.0, 0.0])
    u_lead, st_lead = _driver_command(idm(sc), nv, [10.0, 10.0, 0.0, 0.9, 0.0])
    u_behind, _ = _driver_command(idm(sc), nv, [-10.0, 10.0, 0.0, 1.0, 0.0])
    assert u_free == pytest.approx(idm_acceleration(14.0, 16.0, None, 0.0, sc.nv_driver))
    assert u_behind == pytest.approx(u_free)  # a car behind is no leader
    assert st_free[2] == 0 and st_lead[2] == 1
    assert u_lead == pytest.approx(A.vehicle.u_min_m_s2)  # 5.5 m gap, closing at 4 m/s: brake
    # The command is held between updates and the status says "rule" (code 3).
    assert st_lead[0] == 3


def _follower_command(driver, x_nv, ego, leader):
    sim = Simulator(driver)
    ctx = driver.GetMyContextFromRoot(sim.get_mutable_context())
    for name, x in (("nv_state", x_nv), ("ego_state", ego), ("leader_state", leader)):
        driver.GetInputPort(name).FixValue(ctx, np.asarray(x, float))
    sim.Initialize()
    sim.AdvanceTo(0.0)
    return driver.GetOutputPort("u").Eval(ctx)[0]


def test_rule_followers_follow_the_nearer_car_ahead(recorded_csv):
    """K NVs: an IDM follower follows its leader NV, or the ego when that is in its lane and
    nearer; the aggressive and replayed followers are never faster than IDM behind the NV."""
    sc = load_scenario("platoon").replace(nv_driver={"model": "idm",
                                                     "replay_csv": str(recorded_csv[0])})
    far_ego, nv = [-1e4, 0.0, 0.0, -10.0, 0.0], [0.0, 14.0, 0.0]
    idm = nv_driver_system(sc, 1)
    assert isinstance(idm, NvIdmDriver) and idm.HasInputPort("leader_state")
    p, L = sc.nv_driver, sc.vehicle.length_m
    u = _follower_command(idm, nv, far_ego, [30.0, 12.0, 0.0])
    assert u == pytest.approx(idm_acceleration(14.0, 12.0, 30.0 - L, 2.0, p)) and u < -0.5
    # The ego cuts in between, 15 m ahead: the nearer car ahead is the one followed.
    u_ego = _follower_command(idm, nv, [15.0, 12.0, 0.0, 0.9, 0.0], [30.0, 12.0, 0.0])
    assert u_ego == pytest.approx(max(idm_acceleration(14.0, 12.0, 15.0 - L, 2.0, p), -5.0))
    assert u_ego < u - 0.5
    for model in ("aggressive", "replay"):
        drv = nv_driver_system(sc.replace(nv_driver={"model": model}), 1)
        assert drv.HasInputPort("leader_state")
        free = _follower_command(drv, nv, far_ego, [200.0, 14.0, 0.0])
        close = _follower_command(drv, nv, far_ego, [12.0, 10.0, 0.0])
        assert close <= max(idm_acceleration(14.0, 18.0, 12.0 - L, 4.0, p), -5.0) + 1e-9
        assert close < free - 1.0


def test_aggressive_contests_a_cut_in_and_yields_once_it_lost():
    sc = A.replace(nv_driver={"model": "aggressive"})
    nv = [0.0, 14.0, 0.0]
    attempting = [8.0, 14.0, 0.0, 0.2, 0.3]   # ego ahead, moving out of the acceleration lane
    assert contesting(sc.vehicle, sc.road, sc.nv_driver, nv, attempting)
    u, st = _driver_command(NvAggressiveDriver.from_scenario(sc), nv, attempting)
    assert u == pytest.approx(A.vehicle.u_max(14.0)) and st[2] == 1
    idm = NvIdmDriver.from_scenario(sc.replace(nv_driver={"model": "idm"}))
    u_idm, _ = _driver_command(idm, nv, attempting)
    assert u > u_idm + 1.0  # IDM ignores a car that is not yet in its lane
    # Far ahead, still on the ramp without intent, or already in its lane: no contest.
    assert not contesting(sc.vehicle, sc.road, sc.nv_driver, nv, [40.0, 14.0, 0.0, 0.2, 0.3])
    assert not contesting(sc.vehicle, sc.road, sc.nv_driver, nv, [8.0, 14.0, 0.0, 0.0, 0.0])
    in_lane = [8.0, 14.0, 0.0, 0.9, 0.3]
    assert not contesting(sc.vehicle, sc.road, sc.nv_driver, nv, in_lane)
    u_lost, _ = _driver_command(NvAggressiveDriver.from_scenario(sc), nv, in_lane)
    assert u_lost < 0  # follows the ego by IDM: brakes for a 3.5 m gap


@pytest.mark.parametrize("study", ["A", "B", "C"])
@pytest.mark.parametrize("model", ["idm", "aggressive"])
def test_aimpc_merges_against_unmodelled_drivers_without_collision(study, model):
    sc = load_scenario(study).replace(nv_driver={"model": model})
    run = run_closed_loop(sc, "aimpc", backend=TEST_BACKEND)
    assert not run.metrics.collision and not run.metrics.ran_off_ramp
    assert run.metrics.min_gap_m > 0.5
    if study == "A":
        assert run.metrics.merged
    else:
        # B and C: the rule drivers do not yield as the joint model predicts; with
        # the spacing required on both samples of every period the ego's body is in the NV's
        # lane, the merge ahead is given up, the ramp-end way out brakes the ego and it merges
        # behind after 8 s: it must still be on the ramp, before its end, moving into lane 1.
        assert run.metrics.merged or (run.ego[-1, 0] + sc.vehicle.length_m / 2
                                      < sc.road.ramp_end_m and run.ego[-1, 4] > 0)
    js = run.to_json()
    assert js["nv_model"] == model and js["nvs"][0]["cost_increase"] is None
    assert set(js["nvs"][0]["nv_status_counts"]) == {"rule"}
    # The rule drivers never exceed the vehicle's command limits or their desired speed much.
    assert np.all(run.nv[0][:, 1] <= sc.nvs[0].v_ref + (sc.nv_driver.aggr_dv_m_s if model ==
                                                  "aggressive" else 0.0) + 0.2)


def test_replay_follows_the_recording_and_does_not_react(recorded_csv):
    path, rec_run = recorded_csv
    sc = A.replace(nv_driver={"model": "replay", "replay_csv": str(path)})
    a = run_closed_loop(sc, "cv", backend=TEST_BACKEND, hindrance=False)
    b = run_closed_loop(sc, "aimpc", backend=TEST_BACKEND, hindrance=False)
    # Tracks the recording to centimetres although the ego drives differently ...
    assert np.max(np.abs(a.nv[0][:, 0] - rec_run.nv[0][:, 0])) < 0.05
    assert np.max(np.abs(a.nv[0][:, 1] - rec_run.nv[0][:, 1])) < 0.05
    # ... and the same under two ego methods (to round-off: the exact plants step at the same
    # event times in both runs): the replayed NV does not react.
    assert np.max(np.abs(a.ego[:, 0] - b.ego[:, 0])) > 0.5
    np.testing.assert_allclose(a.nv, b.nv, rtol=0, atol=1e-12)
    assert a.to_json()["nvs"][0]["nv_status_counts"] == {"replay": 21}


def test_replay_shifts_to_the_nv_start_and_holds_speed_after_the_end(tmp_path):
    t = np.arange(0, 2.01, 0.1)
    path = tmp_path / "short.csv"
    _write_csv(path, t + 100.0, 500.0 + 12.0 * t, np.full_like(t, 12.0), np.zeros_like(t))
    sc = A.replace(nv_driver={"model": "replay", "replay_csv": str(path)},
                   initial={"nv_offset_m": 5.0, "nv_v0_m_s": 9.0}, sim={"duration_s": 4.0})
    run = run_closed_loop(sc, "cv", backend=TEST_BACKEND, hindrance=False)
    assert run.nv[0][0, 0] == pytest.approx(5.0) and run.nv[0][0, 1] == pytest.approx(12.0)
    np.testing.assert_allclose(run.nv[0][:, 0], 5.0 + 12.0 * run.t, atol=1e-6)
    counts = run.to_json()["nvs"][0]["nv_status_counts"]
    assert counts.get("replay_end", 0) >= 4  # t > 2 s: past the recording


@pytest.mark.parametrize("text,needle", [
    ("t,s,v\n0,0,1\n", "missing column(s) a"),
    ("t,s,v,a\n0,0,1,0\n", "at least 2 rows"),
    ("t,s,v,a\n0,0,1,0\n0,1,1,0\n", "strictly increasing"),
    ("t,s,v,a\n0,0,1,0\n1,x,1,0\n", "row 3: not a number"),
    ("t,s,v,a\n0,0,1,0\n1,nan,1,0\n", "finite"),
])
def test_replay_csv_errors(tmp_path, text, needle):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as exc:
        read_recording(path)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_nv_driver_section_and_cli(capsys, tmp_path, recorded_csv):
    sc = scenario_from_dict({"nv_driver": {"model": "idm", "idm_T_s": 1.0}})
    assert sc.nv_driver.model == "idm" and sc.nv_driver.idm_T_s == 1.0
    # ``nv_model:`` at the top is the shorthand for nv_driver.model.
    sc = scenario_from_dict({"nv_model": "aggressive", "nv_driver": {"idm_T_s": 1.0}})
    assert sc.nv_driver.model == "aggressive" and sc.nv_driver.idm_T_s == 1.0
    with pytest.raises(ValueError) as exc:
        scenario_from_dict({"nv_model": "idm", "nv_driver": {"model": "qcqp"}})
    assert "contradicts" in str(exc.value)
    with pytest.raises(ValueError) as exc:
        scenario_from_dict({"nv_model": 3})
    assert "nv_driver.model" in str(exc.value)
    for bad, needle in [({"model": "human"}, "nv_driver.model"),
                        ({"idm_T_s": -1.0}, "nv_driver.idm_T_s"),
                        ({"period_s": 5.0}, "nv_driver.period_s"),
                        ({"model": "replay"}, "--nv-csv"),
                        ({"wrong": 1}, "unknown key")]:
        with pytest.raises(ValueError) as exc:
            scenario_from_dict({"nv_driver": bad})
        assert needle in str(exc.value)
    assert main(["run", "--nv-model", "replay"]) == 2
    assert "--nv-csv" in capsys.readouterr().err
    assert main(["run", "--nv-csv", str(tmp_path / "missing.csv")]) == 2
    assert "not a readable regular file" in capsys.readouterr().err
    rc = main(["run", "--scenario", "A", "--nv-model", "idm", "--backend", TEST_BACKEND,
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["nv_model"] == "idm" and d["merged"] and not d["collision"]
    assert set(d["nvs"][0]["safety"]) == {"lane_entry_time_s", "min_time_headway_s", "min_ttc_s",
                                "max_drac_m_s2", "pet_s", "ramp_margin_m"}
    assert d["nvs"][0]["safety"]["min_time_headway_s"] > 0
