"""Fault injection: under every fault kind the closed loop completes, the faults are
visible in the step records and the CLI's JSON, every command is finite and admissible, and the
ego does not collide (scenario A, 3 s, the licence-free bnb backend)."""

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.faults import (OBS_KINDS, SOLVER_KINDS, FaultInjector, InjectedSolverError,
                                faults_injected)
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import FAULT_KINDS, FaultParams, FaultSpec, load_scenario
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.solvers import solve
from aimpc_drake.solvers.faulty import faulty_solve
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb

from tests.helpers import update1, TEST_BACKEND, assert_ego_admissible

SC = load_scenario("A")
DURATION_S = 3.0
STEPS = 8  # t = 0, 0.4, ..., 2.8


def with_faults(scenario, kind, rate, seed=1):
    """The fixture-style helper: ``scenario`` with one fault kind at ``rate`` and ``seed``."""
    return scenario.replace(faults=FaultParams({kind: FaultSpec(rate, seed)}))


def check_run(run, scenario):
    """Completion, accounting, finite admissible commands, no collision."""
    assert len(run.steps) == STEPS
    assert sum(run.status_counts().values()) == STEPS
    assert_ego_admissible(run, scenario.vehicle)
    assert np.all(np.isfinite(run.ego)) and np.all(np.isfinite(run.nv))
    assert not run.metrics.collision


@pytest.fixture(scope="module", params=[(k, r) for k in FAULT_KINDS for r in (0.5, 1.0)],
                ids=[f"{k}@{r}" for k in FAULT_KINDS for r in (0.5, 1.0)])
def faulty_run(request):
    kind, rate = request.param
    sc = with_faults(SC, kind, rate)
    return kind, rate, sc, run_closed_loop(sc, "aimpc", backend=TEST_BACKEND,
                                           duration_s=DURATION_S, hindrance=False)


def test_run_completes_safely_under_fault(faulty_run):
    _, _, sc, run = faulty_run
    check_run(run, sc)


def test_faults_are_visible_and_match_the_schedule(faulty_run):
    kind, rate, sc, run = faulty_run
    inj = FaultInjector(sc.faults, sc.dt_s)
    expected = sum(inj.fires(kind, k) for k in range(STEPS))
    if rate == 1.0:
        assert expected == STEPS
    counts = faults_injected(run.steps)
    if kind in SOLVER_KINDS:
        # A solver fault can only act on a step that reaches the solver.
        solved = [s for s in run.steps if s.solver_status != "not_solved"]
        assert counts.get(kind, 0) == sum(inj.fires(kind, round(s.t / sc.dt_s)) for s in solved)
        assert counts.get(kind, 0) >= 1
    else:
        assert counts.get(kind, 0) == expected
    for s in run.steps:
        if kind in s.faults and kind in ("solver_fail", "solver_none", "solver_garbage",
                                         "solver_timeout"):
            assert s.status in ("fallback_shifted", "fallback_safe_stop")
            assert s.solver_status in ("exception", "no_result", "unusable_point",
                                       "time_limit_no_incumbent")


def test_total_solver_failure_brakes_in_lane():
    sc = with_faults(SC, "solver_fail", 1.0)
    run = run_closed_loop(sc, "aimpc", backend=TEST_BACKEND, duration_s=DURATION_S,
                          hindrance=False)
    check_run(run, sc)
    assert run.status_counts() == {"fallback_safe_stop": STEPS}
    # On the acceleration-lane side the ego cannot touch the NV: it brakes just enough to stop
    # before the ramp end (20 % margin), never accelerates, and keeps lane 0 throughout.
    s_end = (sc.road.ramp_end_m - 0.5 * sc.vehicle.length_m
             - sc.ego_mpc.ramp_stop_margin_m)  # aimed the way-out margin before the end
    v0 = sc.initial.ego_v0_m_s
    d = s_end - v0 * sc.vehicle.tau_s - 2.0
    assert run.steps[0].command[0] == pytest.approx(-1.2 * v0**2 / (2 * d))
    assert run.steps[0].command[1] == 0.0
    assert all(s.command[1] == 0.0 and s.command[0] <= 0.0 for s in run.steps)
    assert np.all(run.ego[:, 3] < 0.05)   # stayed in the acceleration lane
    assert all("InjectedSolverError" in s.detail for s in run.steps)


def test_dropped_observation_uses_the_prediction_then_stops():
    sc = with_faults(SC, "obs_drop", 0.5, seed=3)
    run = run_closed_loop(sc, "aimpc", backend=TEST_BACKEND, duration_s=DURATION_S,
                          hindrance=False)
    for s in run.steps:
        if "obs_drop" in s.faults:
            assert s.status in ("predicted_nv", "bad_input", "fallback_safe_stop")
        else:
            assert s.status not in ("predicted_nv", "bad_input")
    # The estimator did not enter the dropped samples.
    est = run.estimator_status[0][:, 0]
    assert np.count_nonzero(est == 4) == sum("obs_drop" in s.faults for s in run.steps)


def test_same_seed_same_run_other_seed_other_schedule():
    a = run_closed_loop(with_faults(SC, "obs_noise", 1.0, 5), "cv", backend=TEST_BACKEND,
                        duration_s=1.2, hindrance=False)
    b = run_closed_loop(with_faults(SC, "obs_noise", 1.0, 5), "cv", backend=TEST_BACKEND,
                        duration_s=1.2, hindrance=False)
    assert [s.command for s in a.steps] == [s.command for s in b.steps]
    inj = [FaultInjector(FaultParams({"solver_fail": FaultSpec(0.5, seed)}), 0.4)
           for seed in (1, 2)]
    sched = [[i.fires("solver_fail", k) for k in range(40)] for i in inj]
    assert sched[0] != sched[1] and 5 < sum(sched[0]) < 35


def test_faulty_solve_semantics():
    m = JointMiqp.from_scenario(SC, "cv")
    upd = update1(m, 0.0, np.array([0, 10, 0, 0, 0.0]), np.array([0, 12, 0.0]), 0,
                   np.full(3, 1 / 3), 0.0, 0.0)
    kw = dict(backend=TEST_BACKEND, structured=StructuredMergeBnb(m).bound(upd))

    def inj(kind):
        return FaultInjector(FaultParams({kind: FaultSpec(1.0)}), 0.4)

    with pytest.raises(InjectedSolverError):
        faulty_solve(solve, inj("solver_fail"), 0, m.prog, **kw)
    assert faulty_solve(solve, inj("solver_none"), 0, m.prog, **kw) == (None, "solver_none")
    res, _ = faulty_solve(solve, inj("solver_garbage"), 0, m.prog, **kw)
    assert res.is_success() and np.all(np.isnan(res.get_x_val()))
    res, _ = faulty_solve(solve, inj("solver_timeout"), 0, m.prog, **kw)
    assert res.status == "time_limit_no_incumbent" and not res.is_success()
    res, kind = faulty_solve(solve, None, 0, m.prog, **kw)
    assert kind is None and res.status == "optimal"
    full = res
    # Stopped after one node: with no warm start there is no incumbent yet (this instance needs
    # more than one node); warm-started from the optimum it keeps that incumbent.  Never
    # "optimal": the injected timeout is reported as a timeout.
    res, _ = faulty_solve(solve, inj("solver_timeout_incumbent"), 0, m.prog, **kw)
    assert res.status == "time_limit_no_incumbent" and not res.is_success()
    assert full.nodes > 1
    res, _ = faulty_solve(solve, inj("solver_timeout_incumbent"), 0, m.prog,
                          initial_guess=full.get_x_val(), **kw)
    assert res.status == "time_limit_incumbent" and res.is_success()
    assert res.get_optimal_cost() == pytest.approx(full.get_optimal_cost(), rel=1e-4)
    assert "injected fault: solver_timeout_incumbent" in res.detail


def test_yaml_faults_section(tmp_path):
    path = tmp_path / "f.yaml"
    path.write_text("name: F\nfaults:\n  obs_noise: {rate: 0.5, seed: 2}\n"
                    "  solver_fail: {rate: 0.1}\n  obs_noise_sigma: [1.0, 0.5, 0.0]\n")
    sc = load_scenario(path)
    assert sc.faults.specs["obs_noise"] == FaultSpec(0.5, 2)
    assert sc.faults.rate("solver_fail") == 0.1 and sc.faults.rate("obs_drop") == 0.0
    assert sc.faults.obs_noise_sigma == (1.0, 0.5, 0.0)


def test_cli_fault_options_show_in_json(capsys):
    rc = main(["run", "--scenario", "A", "--backend", TEST_BACKEND, "--duration", "2",
               "--json", "--fault", "solver_fail:1:0", "--fault", "obs_noise:1:4",
               "--obs-noise-sigma", "0.3,0.1,0.1"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["faults_injected"] == {"solver_fail": 5, "obs_noise": 5}
    assert d["solver_status_counts"] == {"fallback_safe_stop": 5}
    assert d["collision"] is False
    assert set(d["nvs"][0]["nv_status_counts"]) <= {"optimal", "soft_keepout", "fallback"}
    assert sum(d["nvs"][0]["estimator_status_counts"].values()) >= 5  # logged at 0, 0.4, ..., 2.0


def test_no_faults_no_fault_system():
    from aimpc_drake.diagram import build_closed_loop

    names = {s.get_name() for s in build_closed_loop(SC, "aimpc").diagram.GetSystems()}
    assert "nv_observation_faults_1" not in names
    for kind in OBS_KINDS:
        names = {s.get_name() for s in build_closed_loop(with_faults(SC, kind, 0.2),
                                                          "aimpc").diagram.GetSystems()}
        assert "nv_observation_faults_1" in names
