"""Input validation: every bad scenario input or CLI argument gives one clear message
naming the field and the allowed range; ValueError from the library, exit status 2 from the CLI,
never a traceback.  Each case below is a row of the table in docs/robustness.md."""

import math

import numpy as np
import pytest
import yaml

from aimpc_drake.cli import main
from aimpc_drake.params import (FaultParams, FaultSpec, Scenario, VehicleParams, load_scenario,
                                parse_fault, scenario_from_dict)
from aimpc_drake.systems.ego_controller import AimpcController
from aimpc_drake.systems.estimator import KEPT_BAD_INPUT, NvWeightEstimator
from aimpc_drake.systems.nv_controller import NV_STATUS_FALLBACK, NvQcqpController
from tests.helpers import run_system

SC = load_scenario("A")

# (id, scenario dict, text the one-line message must contain)
BAD_DICTS = [
    # unknown keys
    ("unknown-top-key", {"bogus": 1}, "unknown scenario key(s): bogus"),
    ("unknown-section-key", {"initial": {"warp": 9}}, "unknown key(s) in 'initial': warp"),
    ("unknown-int-key", {"vehicle": {1: 2}}, "unknown key(s) in 'vehicle': 1"),
    ("unknown-fault-kind", {"faults": {"meteor": {"rate": 1}}}, "unknown key(s) in 'faults'"),
    ("unknown-fault-key", {"faults": {"obs_noise": {"rate": 1, "sigma": 3}}},
     "unknown key(s) in 'faults.obs_noise': sigma"),
    # wrong types
    ("top-not-mapping", [1, 2], "must be a mapping"),
    ("section-not-mapping", {"vehicle": 3}, "section 'vehicle' must be a mapping"),
    ("section-empty-list", {"vehicle": []}, "section 'vehicle' must be a mapping"),
    ("string-number", {"initial": {"ego_v0_m_s": "fast"}}, "initial.ego_v0_m_s must be a number"),
    ("bool-number", {"vehicle": {"tau_s": True}}, "vehicle.tau_s must be a number"),
    ("float-int", {"ego_mpc": {"N": 2.5}}, "ego_mpc.N must be an integer"),
    ("bool-int", {"ego_mpc": {"N": True}}, "ego_mpc.N must be an integer"),
    ("string-int", {"estimator": {"r": "3"}}, "estimator.r must be an integer"),
    ("weights-not-list", {"nv_mpc": {"q": 1.0}}, "nv_mpc.q must be a list of three numbers"),
    ("weights-strings", {"nv_mpc": {"q": ["a", "b", "c"]}}, "nv_mpc.q must be a list"),
    ("name-not-string", {"name": 3}, "name must be a string"),
    ("paper-result-list", {"paper_result": [1]}, "paper_result must be a mapping"),
    ("fault-rate-string", {"faults": {"obs_drop": {"rate": "often"}}},
     "faults.obs_drop.rate must be a number"),
    ("faults-not-mapping", {"faults": 3}, "section 'faults' must be a mapping"),
    ("sigma-not-list", {"faults": {"obs_noise_sigma": 1}}, "faults.obs_noise_sigma must be a list"),
    # non-physical values
    ("dt-zero", {"ego_mpc": {"dt_s": 0.0}, "nv_mpc": {"dt_s": 0.0}}, "ego_mpc.dt_s = 0.0"),
    ("dt-negative", {"ego_mpc": {"dt_s": -0.4}}, "ego_mpc.dt_s"),
    ("dt-mismatch", {"nv_mpc": {"dt_s": 0.2}}, "nv_mpc.dt_s = 0.2 is out of range: allowed equal"),
    ("dt-nan", {"ego_mpc": {"dt_s": math.nan}}, "ego_mpc.dt_s = nan"),
    ("dt-inf", {"ego_mpc": {"dt_s": math.inf}}, "a finite number"),
    ("N-zero", {"ego_mpc": {"N": 0}}, "ego_mpc.N = 0 is out of range: allowed integer in [1, 200]"),
    ("T-zero", {"nv_mpc": {"T": 0}}, "nv_mpc.T = 0"),
    ("r-zero", {"estimator": {"r": 0}}, "estimator.r = 0"),
    ("tau-zero", {"vehicle": {"tau_s": 0.0}}, "vehicle.tau_s = 0.0 is out of range: allowed >= 0.01 s"),
    ("tau-negative", {"vehicle": {"tau_s": -1.0}}, "vehicle.tau_s"),
    ("omega-zero", {"vehicle": {"omega_n_rad_s": 0}}, "vehicle.omega_n_rad_s"),
    ("zeta-negative", {"vehicle": {"zeta": -1}}, "vehicle.zeta"),
    ("length-zero", {"vehicle": {"length_m": 0}}, "vehicle.length_m"),
    ("width-negative", {"vehicle": {"width_m": -1.8}}, "vehicle.width_m"),
    ("umin-positive", {"vehicle": {"u_min_m_s2": 1.0}}, "vehicle.u_min_m_s2 = 1.0"),
    ("b-negative", {"vehicle": {"b1_m_s2": -1.0}}, "vehicle.b1_m_s2/b2_m_s2"),
    ("slope-positive", {"vehicle": {"m1_1_s": 0.1}}, "vehicle.m1_1_s = 0.1"),
    ("braking-inadmissible", {"vehicle": {"m2_1_s": -0.5}}, "vehicle.v_max_m_s"),
    ("vmax-zero", {"vehicle": {"v_max_m_s": 0.0}}, "vehicle.v_max_m_s"),
    ("neg-weight-qv", {"ego_mpc": {"q_v": -1.0}}, "ego_mpc.q_v = -1.0 is out of range: allowed >= 0"),
    ("neg-weight-ql", {"ego_mpc": {"q_l": -0.1}}, "ego_mpc.q_l"),
    ("neg-terminal", {"ego_mpc": {"terminal_weight": -5}}, "ego_mpc.terminal_weight"),
    ("zero-qua", {"ego_mpc": {"q_ua": 0.0}}, "ego_mpc.q_ua = 0.0"),
    ("neg-gap", {"ego_mpc": {"gap_m": -1.0}}, "ego_mpc.gap_m"),
    ("neg-time-gap", {"ego_mpc": {"time_gap_s": -0.5}}, "ego_mpc.time_gap_s"),
    ("huge-time-gap", {"ego_mpc": {"time_gap_s": 5.0}}, "ego_mpc.time_gap_s"),
    ("neg-vref", {"ego_mpc": {"v_ref_m_s": -1.0}}, "ego_mpc.v_ref_m_s"),
    ("vref-above-envelope", {"ego_mpc": {"v_ref_m_s": 50.0}}, "ego_mpc.v_ref_m_s = 50.0"),
    ("nv-vref-above-envelope", {"nv_mpc": {"v_ref_m_s": 40.0}}, "nv_mpc.v_ref_m_s = 40.0"),
    ("lref-2", {"ego_mpc": {"l_ref": 2}}, "ego_mpc.l_ref = 2"),
    ("lane-changes-2", {"ego_mpc": {"max_lane_changes": 2}}, "ego_mpc.max_lane_changes"),
    ("nv-weights-sum", {"nv_mpc": {"q": [0.5, 0.5, 0.5]}}, "weights summing to 1"),
    ("nv-weights-negative", {"nv_mpc": {"q": [-0.5, 1.0, 0.5]}}, "each weight >= 0"),
    ("nv-weights-two", {"nv_mpc": {"q": [0.5, 0.5]}}, "three weights"),
    ("nv-weights-nan", {"nv_mpc": {"q": [math.nan, 0.5, 0.5]}}, "nv_mpc.q"),
    ("alpha0-sum", {"estimator": {"alpha0": [1, 1, 1]}}, "estimator.alpha0"),
    ("alpha0-negative", {"estimator": {"alpha0": [-1, 1, 1]}}, "estimator.alpha0"),
    ("slack-weight-zero", {"nv_mpc": {"ego_slack_weight": 0.0}}, "nv_mpc.ego_slack_weight"),
    ("ellipse-a-zero", {"nv_mpc": {"ellipse_a_m": 0.0}}, "nv_mpc.ellipse_a_m = 0.0"),
    ("ellipse-a-below-L", {"nv_mpc": {"ellipse_a_m": 3.0}}, "nv_mpc.ellipse_a_m = 3.0 is out of "
     "range: allowed >= vehicle.length_m"),
    ("ellipse-b-small", {"nv_mpc": {"ellipse_b_lanes": 0.5}}, "(0.5, 1.0) lanes"),
    ("ellipse-b-large", {"nv_mpc": {"ellipse_b_lanes": 1.0}}, "nv_mpc.ellipse_b_lanes"),
    ("lane-width-zero", {"road": {"lane_width_m": 0.0}}, "road.lane_width_m"),
    # a start inside the other car: lanes narrower than a car put the NV on the ego at start
    ("start-inside-other-car", {"road": {"lane_width_m": 1.5}},
     "road.lane_width_m = 1.5 is out of range: allowed > vehicle.width_m"),
    ("n-lanes", {"road": {"n_lanes": 2}}, "road.n_lanes"),
    ("ego-lane", {"road": {"ego_lane0": 1}}, "road.ego_lane0"),
    ("nv-lane", {"road": {"nv_lane": 2}}, "road.nv_lane"),
    # ramp end behind (or on) the ego
    ("ramp-end-behind", {"road": {"ramp_end_m": -10.0}}, "road.ramp_end_m = -10.0"),
    ("ramp-end-on-ego", {"road": {"ramp_end_m": 2.0}}, "road.ramp_end_m = 2.0"),
    ("ramp-end-behind-start", {"initial": {"ego_s0_m": 200.0}}, "road.ramp_end_m"),
    # speeds outside [0, admissible max]
    ("ego-speed-negative", {"initial": {"ego_v0_m_s": -3.0}}, "initial.ego_v0_m_s = -3.0"),
    ("nv-speed-negative", {"initial": {"nv_v0_m_s": -0.1}}, "initial.nv_v0_m_s"),
    ("ego-speed-too-high", {"initial": {"ego_v0_m_s": 40.0}},
     "initial.ego_v0_m_s = 40.0 is out of range: allowed [0, 36] m/s"),
    ("nv-speed-too-high", {"initial": {"nv_v0_m_s": 37.0}}, "initial.nv_v0_m_s = 37.0"),
    ("offset-inf", {"initial": {"nv_offset_m": math.inf}}, "initial.nv_offset_m"),
    ("duration-zero", {"sim": {"duration_s": 0}}, "sim.duration_s = 0.0"),
    ("duration-negative", {"sim": {"duration_s": -8}}, "sim.duration_s"),
    # fault parameters
    ("fault-rate-high", {"faults": {"obs_drop": {"rate": 1.5}}}, "faults.obs_drop.rate = 1.5"),
    ("fault-rate-negative", {"faults": {"solver_fail": {"rate": -0.1}}}, "faults.solver_fail.rate"),
    ("fault-seed-negative", {"faults": {"solver_fail": {"rate": 0.1, "seed": -1}}},
     "faults.solver_fail.seed = -1"),
    ("fault-seed-float", {"faults": {"solver_fail": {"rate": 0.1, "seed": 1.5}}},
     "faults.solver_fail.seed must be an integer"),
    ("sigma-negative", {"faults": {"obs_noise_sigma": [-1, 0, 0]}}, "faults.obs_noise_sigma"),
    ("sigma-two", {"faults": {"obs_noise_sigma": [1, 0]}}, "faults.obs_noise_sigma"),
    # the operational envelope (params.py, MAX_ABS and the *_MAX limits): values that are finite
    # but would overflow the models, hang a run or abort inside Drake
    ("huge-int-number", {"initial": {"ego_v0_m_s": 10 ** 400}}, "initial.ego_v0_m_s = 1000"),
    ("huge-int-N", {"ego_mpc": {"N": 10 ** 400}}, "ego_mpc.N = 1000"),
    ("N-too-large", {"ego_mpc": {"N": 100000}}, "allowed integer in [1, 200]"),
    ("T-too-large", {"nv_mpc": {"T": 1000000}}, "nv_mpc.T = 1000000"),
    ("r-too-large", {"estimator": {"r": 10 ** 9}}, "estimator.r = 1000000000"),
    ("tau-tiny", {"vehicle": {"tau_s": 1e-300}}, "vehicle.tau_s = 1e-300"),
    ("omega-huge", {"vehicle": {"omega_n_rad_s": 1e5}}, "vehicle.omega_n_rad_s"),
    ("dt-tiny", {"ego_mpc": {"dt_s": 1e-300}, "nv_mpc": {"dt_s": 1e-300}}, "ego_mpc.dt_s = 1e-300"),
    ("dt-huge", {"ego_mpc": {"dt_s": 1e300}, "nv_mpc": {"dt_s": 1e300}}, "ego_mpc.dt_s"),
    ("duration-huge", {"sim": {"duration_s": 1e9}}, "sim.duration_s = 1000000000.0"),
    ("offset-huge", {"initial": {"nv_offset_m": 1e5}}, "allowed [-1000, 1000] m"),
    ("offset-1e15", {"initial": {"nv_offset_m": 1e15}}, "initial.nv_offset_m"),
    ("offset-1e308", {"initial": {"nv_offset_m": 1e308}}, "initial.nv_offset_m"),
    ("ego-start-far", {"initial": {"ego_s0_m": -1e300}}, "initial.ego_s0_m"),
    ("ramp-end-far", {"road": {"ramp_end_m": 1e5}}, "road.ramp_end_m = 100000.0"),
    ("sigma-huge", {"faults": {"obs_noise_sigma": [1e300, 1e300, 1e300]}},
     "faults.obs_noise_sigma"),
    ("weight-huge", {"ego_mpc": {"q_v": 1e300}}, "ego_mpc.q_v"),
    ("long-list-value", {"initial": {"ego_v0_m_s": [1] * 20000}},
     "initial.ego_v0_m_s must be a number, got [1, 1, 1, 1, 1, 1, ...]"),
]


@pytest.mark.parametrize("data,needle", [c[1:] for c in BAD_DICTS], ids=[c[0] for c in BAD_DICTS])
def test_bad_scenario_dict_raises_value_error_naming_the_field(data, needle):
    with pytest.raises(ValueError) as e:
        scenario_from_dict(data)
    msg = str(e.value)
    assert needle in msg
    assert "\n" not in msg and len(msg) < 400


def _write(tmp_path, data, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("data,needle", [c[1:] for c in BAD_DICTS if not isinstance(c[1], list)],
                         ids=[c[0] for c in BAD_DICTS if not isinstance(c[1], list)])
def test_bad_scenario_file_exits_2_without_traceback(data, needle, tmp_path, capsys):
    if any(isinstance(v, float) and not math.isfinite(v) for sec in data.values()
           if isinstance(sec, dict) for v in sec.values()):
        pytest.skip("YAML round trip of nan/inf is covered by the text cases")
    path = _write(tmp_path, data)
    assert main(["run", "--scenario", str(path), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("aimpc: error: ")


BAD_TEXTS = [
    ("empty-file", "", "the scenario file is empty"),
    ("comment-only", "# nothing\n", "the scenario file is empty"),
    ("invalid-yaml", "initial: {ego_v0_m_s: [1, \n", "not valid YAML"),
    ("tab-indent", "initial:\n\tego_v0_m_s: 1\n", "not valid YAML"),
    ("duplicate-key", "initial:\n  ego_v0_m_s: 10\n  ego_v0_m_s: 11\n", "duplicate key"),
    ("yaml-nan", "initial:\n  ego_v0_m_s: .nan\n", "initial.ego_v0_m_s = nan"),
    ("yaml-inf", "initial:\n  nv_offset_m: .inf\n", "initial.nv_offset_m = inf"),
    ("huge-number", "initial:\n  ego_v0_m_s: 1e400\n", "initial.ego_v0_m_s"),
    ("scalar-file", "42\n", "must be a mapping"),
    ("list-file", "- a\n- b\n", "must be a mapping"),
    ("unhashable-key", "? [a, b]\n: 1\n", "not valid YAML"),
    ("deep-nesting", "initial: " + "[" * 20000 + "]" * 20000 + "\n", "not valid YAML"),
    ("python-tag", "initial: !!python/object:os.system {}\n", "not valid YAML"),
    ("two-documents", "initial: {}\n---\nsim: {}\n", "not valid YAML"),
]


@pytest.mark.parametrize("text,needle", [c[1:] for c in BAD_TEXTS], ids=[c[0] for c in BAD_TEXTS])
def test_bad_scenario_text(text, needle, tmp_path, capsys):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError) as e:
        load_scenario(path)
    assert needle in str(e.value)
    assert main(["run", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert err.count("\n") == 1, err  # one line, also for PyYAML's multi-line errors


def test_null_nv_reference_speed_means_its_initial_speed(tmp_path):
    """``nv_mpc.v_ref_m_s: null`` is the documented "None: its initial speed"."""
    sc = load_scenario(_write(tmp_path, "nv_mpc:\n  v_ref_m_s: null\n"))
    assert sc.nvs[0].v_ref_m_s is None and sc.nvs[0].v_ref == sc.nvs[0].v0_m_s


def test_unusable_scenario_names(tmp_path, capsys):
    for name in ("x" * 300, str(tmp_path / ("y" * 300) / "a.yaml"), "a\0b"):
        with pytest.raises(ValueError, match="neither a built-in"):
            load_scenario(name)
    assert main(["run", "--scenario", "x" * 300]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and len(err) < 400


def test_missing_file_directory_and_binary(tmp_path, capsys):
    for target, needle in ((tmp_path / "nope.yaml", "neither a built-in"),
                           (tmp_path, "neither a built-in")):
        with pytest.raises(ValueError, match=needle):
            load_scenario(target)
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(ValueError, match="UTF-8"):
        load_scenario(binary)
    assert main(["run", "--scenario", str(binary)]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_missing_fields_take_documented_defaults():
    # Missing keys are not errors: every field has a documented default (params.py).
    sc = scenario_from_dict({"initial": {"ego_v0_m_s": 11.0}})
    assert sc.initial.ego_v0_m_s == 11.0 and sc.nvs[0].v0_m_s == 12.0
    assert scenario_from_dict({"vehicle": None}).vehicle == VehicleParams()


def test_library_constructors_validate_too():
    with pytest.raises(ValueError, match="ego_mpc.N"):
        SC.replace(ego_mpc={"N": True})
    with pytest.raises(ValueError, match="vehicle"):
        Scenario(vehicle={"tau_s": 1.0})
    with pytest.raises(ValueError, match="faults.rate"):
        FaultSpec(rate=2.0)
    with pytest.raises(ValueError, match="faults"):
        FaultParams(specs={"meteor": FaultSpec(0.5)})


BAD_ARGV = [
    (["--ego-speed", "-3"], "initial.ego_v0_m_s"),
    (["--ego-speed", "nan"], "not finite"),
    (["--ego-speed", "fast"], "not a number"),
    (["--nv-speed", "99"], "initial.nv_v0_m_s = 99.0"),
    (["--nv-offset", "inf"], "not finite"),
    (["--nv-weights", "0.5,0.5,0.5"], "summing to 1"),
    (["--nv-weights=-1,1,1"], "nv_mpc.q"),
    (["--nv-weights", "1,0"], "three numbers"),
    (["--duration", "0"], "duration_s"),
    (["--duration", "-1"], "duration_s"),
    (["--time-limit", "0"], "--time-limit = 0.0 is out of range: allowed a finite number > 0 s"),
    (["--nv-offset", "1e308"], "initial.nv_offset_m"),
    (["--nv-offset", "5000"], "allowed [-1000, 1000] m"),
    (["--duration", "1e7"], "sim.duration_s"),
    (["--obs-noise-sigma", "1e300,1e300,1e300"], "faults.obs_noise_sigma"),
    (["--time-limit", "-5"], "--time-limit"),
    (["--method", "magic"], "allowed aimpc, nonadaptive, oracle, cv, ca, contingency or fixed:"),
    (["--backend", "cplex"], "invalid choice"),
    (["--scenario", "Z"], "neither a built-in"),
    (["--fault", "meteor:0.5"], "KIND:RATE[:SEED]"),
    (["--fault", "obs_noise"], "KIND:RATE[:SEED]"),
    (["--fault", "obs_noise:lots"], "RATE must be a number"),
    (["--fault", "obs_noise:2"], "faults.obs_noise.rate = 2.0"),
    (["--fault", "obs_noise:0.5:-1"], "faults.obs_noise.seed = -1"),
    (["--fault", "obs_noise:0.5:1:2"], "KIND:RATE[:SEED]"),
    (["--obs-noise-sigma", "1,2"], "three numbers"),
    (["--obs-noise-sigma=-1,0,0"], "faults.obs_noise_sigma"),
    (["--unknown-flag"], "unrecognized arguments"),
]


@pytest.mark.parametrize("argv,needle", BAD_ARGV, ids=[" ".join(a) for a, _ in BAD_ARGV])
def test_bad_cli_arguments_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(["run", "--backend", "bnb", *argv]))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_parse_fault_good():
    assert parse_fault("obs_drop:0.25:7") == ("obs_drop", FaultSpec(0.25, 7))
    assert parse_fault("solver_fail:1") == ("solver_fail", FaultSpec(1.0, 0))


# ----------------------------------------------------------------- non-finite states at controllers
BAD_STATES = [np.nan, np.inf, -np.inf]


@pytest.mark.parametrize("bad", BAD_STATES)
@pytest.mark.parametrize("where", ["ego_s", "ego_v", "ego_l", "nv_s", "nv_v", "alpha"])
def test_ego_controller_reports_non_finite_input_and_commands_finite(bad, where):
    ego, nv, alpha = [0.0, 10.0, 0.0, 0.0, 0.0], [0.0, 12.0, 0.0], [1 / 3] * 3
    target, i = {"ego_s": (ego, 0), "ego_v": (ego, 1), "ego_l": (ego, 3), "nv_s": (nv, 0),
                 "nv_v": (nv, 1), "alpha": (alpha, 0)}[where]
    target[i] = bad
    c = AimpcController.from_scenario(SC, method="aimpc", backend="bnb")
    ctx = run_system(c, {"ego_state": ego, "nv_state": nv, "alpha": alpha})
    rec = c.GetOutputPort("step_record").Eval(ctx)
    assert rec.status == "bad_input" and "non-finite" in rec.detail
    cmd = np.asarray(c.GetOutputPort("command").Eval(ctx))
    assert np.all(np.isfinite(cmd)) and cmd[1] in (0.0, 1.0)
    if where.startswith("ego"):
        assert cmd[0] == SC.vehicle.u_min_m_s2  # own state unknown: brake hard
    else:
        # Own state known, on the acceleration-lane side: the NV cannot be touched whatever its
        # state; brake just enough to stop before the ramp end.
        # (the MIQP's way-out margin kept: the stop is aimed ramp_stop_margin_m before the end)
        s_end = (SC.road.ramp_end_m - 0.5 * SC.vehicle.length_m
                 - SC.ego_mpc.ramp_stop_margin_m)
        d = s_end - 10.0 * SC.vehicle.tau_s - 2.0
        assert cmd[0] == pytest.approx(-1.2 * 10.0**2 / (2 * d)) and cmd[1] == 0.0


@pytest.mark.parametrize("bad", BAD_STATES)
def test_nv_controller_and_estimator_report_non_finite_input(bad):
    nvc = NvQcqpController.from_scenario(SC)
    ctx = run_system(nvc, {"nv_state": [0.0, bad, 0.0], "ego_state": [0, 10, 0, 0, 0]})
    status = nvc.GetOutputPort("nv_status").Eval(ctx)
    assert status[0] == NV_STATUS_FALLBACK and np.isfinite(nvc.GetOutputPort("u").Eval(ctx)[0])
    est = NvWeightEstimator.from_scenario(SC)
    ctx = run_system(est, {"nv_state": [bad, 12.0, 0.0], "ego_state": [0, 10, 0, 0, 0]})
    assert est.GetOutputPort("estimator_status").Eval(ctx)[0] == KEPT_BAD_INPUT
    assert np.all(np.isfinite(est.GetOutputPort("alpha").Eval(ctx)))


# Other commands (found by an audit of 389 invocations): every one validated before it runs.
BAD_COMMANDS = [
    (["reproduce", "--backend", "bogus"], "invalid choice"),
    (["reproduce", "--backend", "drake-mosek"], "not available here"),
    (["reproduce", "--time-limit", "-1"], "--time-limit"),
    (["reproduce", "--time-limit", "0"], "--time-limit"),
    (["reproduce", "--time-limit", "nan"], "not finite"),
    (["bench", "--time-limit", "0"], "--time-limit"),
    (["bench", "--time-limit", "inf"], "not finite"),
    (["bench", "--scenarios", ","], "--scenarios"),
    (["bench", "--scenarios", "A,Q"], "neither a built-in"),
    (["bench", "--steps", "0"], "integer >= 1"),
    (["bench", "--steps", "-1"], "integer >= 1"),
    (["bench", "--horizons", "100000"], "[2, 200]"),
    (["impute", "x.csv", "--dt", "0.4", "--v-ref", "1e300"], "--v-ref"),
    (["impute", "x.csv", "--dt", "0.4", "--v-ref", "100"], "allowed [0, 36] m/s"),
    (["impute", "x.csv", "--dt", "1e-300", "--v-ref", "14"], "--dt"),
]


@pytest.mark.parametrize("argv,needle", BAD_COMMANDS, ids=[" ".join(a) for a, _ in BAD_COMMANDS])
def test_bad_command_arguments_exit_2_before_running(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:  # argparse's own errors exit from inside main
        raise SystemExit(main(argv))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1


def test_unwritable_out_is_refused_before_the_run(tmp_path, capsys):
    a_file = tmp_path / "i_am_a_file"
    a_file.write_text("x")
    for argv in (["run", "--duration", "0.4", "--out", str(a_file)],
                 ["run", "--duration", "0.4", "--out", str(a_file / "sub")],
                 ["diagram", "--out", str(a_file)],
                 ["reproduce", "--out", str(a_file)],
                 ["run", "--duration", "0.4", "--out", "/proc/aimpc-x"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "--out" in err and "cannot create or write" in err and "Traceback" not in err
        assert err.count("\n") == 1


def test_csv_values_outside_what_a_car_can_do(tmp_path, capsys):
    rows = "\n".join(f"{0.4 * k:.1f},{10.0 * k:.1f},{v},0.0" for k, v in enumerate((10, 1200, 10)))
    p = tmp_path / "fast.csv"
    p.write_text("t,s,v,a\n" + rows + "\n")
    assert main(["impute", str(p), "--dt", "0.4", "--v-ref", "14", "--window", "1"]) == 2
    err = capsys.readouterr().err
    assert "row 3, column v = 1200 is out of range" in err and "Traceback" not in err
    p.write_text("\ufefft,s,v,a\n0,0,10,0\n0.4,4,10,0\n")  # a BOM from a spreadsheet is fine
    assert main(["impute", str(p), "--dt", "0.4", "--v-ref", "14", "--window", "1"]) == 0


def test_broken_pipe_exits_without_traceback(tmp_path):
    """``aimpc run --json | true``: the reader has left before the JSON is written (a closed
    pipe); one status, no traceback on stderr."""
    import subprocess
    import sys

    cmd = (f"{sys.executable} -m aimpc_drake.cli run --duration 0.8 --backend bnb --json "
           f"| true; exit ${{PIPESTATUS[0]}}")
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr
    assert proc.returncode == 1
