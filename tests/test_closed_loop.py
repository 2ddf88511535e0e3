"""Closed-loop runs: every method on scenario A and aiMPC on every built-in K-NV scenario
(Drake's Simulator, no collision, logged statuses, the JSON of one schema for every K)."""

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.metrics import compute_metrics
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop
from tests.helpers import TEST_BACKEND, assert_ego_admissible

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

SC = load_scenario("A")


@pytest.fixture(scope="module", params=["aimpc", "nonadaptive", "cv", "ca"])
def run(request):
    return run_closed_loop(SC, request.param, backend=TEST_BACKEND, time_limit_s=10.0)


def test_no_collision_and_admissible(run):
    m = run.metrics
    assert not m.collision
    assert not m.ran_off_ramp
    # Admissibility is imposed at the sampling instants (the command is held in between).
    assert_ego_admissible(run, SC.vehicle)


def test_twenty_steps_logged(run):
    # 8 s at 0.4 s: 20 control steps (t = 0 .. 7.6), each with a status and a backend.
    assert len(run.steps) == 20
    np.testing.assert_allclose([s.t for s in run.steps], 0.4 * np.arange(20), atol=1e-9)
    assert sum(run.status_counts().values()) == 20
    assert all(s.backend == TEST_BACKEND for s in run.steps if s.backend != "none")
    st = run.solve_time_ms()
    solved = [1e3 * s.solve_time_s for s in run.steps if s.backend != "none"]
    assert st["n"] == len(solved) > 0 and min(solved) > 0
    assert st["max"] == pytest.approx(max(solved)) and st["median"] == pytest.approx(
        float(np.median(solved)))


def test_lane_command_is_integer_and_ego_never_straddles_beside_nv(run):
    ul = run.command[:, 1]
    assert set(np.unique(ul)) <= {0.0, 1.0}
    # Straddling the lane line next to the NV for long is what the chattering prototype did.
    beside = (np.abs(run.ego[:, 0] - run.nv[0][:, 0]) < SC.vehicle.length_m)
    straddle = (run.ego[:, 3] > 0.3) & (run.ego[:, 3] < 0.7)
    assert np.count_nonzero(beside & straddle) == 0


def test_metrics_detect_a_collision():
    t = np.linspace(0, 1, 11)
    ego = np.zeros((11, 5))
    ego[:, 0] = 10 * t
    ego[:, 3] = np.linspace(0, 1, 11)
    nv = np.zeros((11, 3))
    nv[:, 0] = 10 * t + 1.0
    m = compute_metrics(SC, t, ego, nv[None], np.zeros(11), nv_free_travel_m=(12.0,))
    assert m.collision
    assert m.nv_hindrance_m == pytest.approx((2.0,))
    nv[:, 0] += 20
    m = compute_metrics(SC, t, ego, nv[None], np.zeros(11), nv_free_travel_m=None)
    assert not m.collision and m.merged and m.merge_position == "behind"


def test_infeasible_step_is_handled_by_the_soft_gap_rung():
    """Study A, aiMPC: with the spacing required on both samples of every period the body is
    in the NV's lane, the step 0.8 s into the lane change is solved: every step is optimal.  A random-study case (CA baseline) still has two proven
    infeasible steps: by default the safe stop takes them; with ``soft_gap_fallback`` the
    soft-gap rung is tried first at each (all four levels, none feasible here) and the ladder
    falls through to the safe stop; the run merges without a collision either way."""
    run = run_closed_loop(SC, "aimpc", backend=TEST_BACKEND, time_limit_s=10.0)
    assert run.status_counts() == {"optimal": len(run.steps)}
    sc = SC.replace(initial={"ego_v0_m_s": 13.59, "nv_v0_m_s": 6.37, "nv_offset_m": 3.13},
                    nv_mpc={"q": (0.2232, 0.4997, 0.2771)})
    for soft in (False, True):
        run = run_closed_loop(sc.replace(ego_mpc={"soft_gap_fallback": soft}), "ca",
                              backend=TEST_BACKEND, time_limit_s=10.0)
        bad = [s for s in run.steps if s.status == "fallback_safe_stop"]
        assert len(bad) >= 1 and all(s.solver_status == "infeasible" for s in bad)
        tried = all("soft gap 0.0: infeasible" in s.detail for s in bad)
        assert tried == soft
        ul = np.array([s.command[1] for s in run.steps])
        assert not np.any(np.diff(ul) < 0)  # 0 -> 1 once, never back
        assert run.metrics.merged and not run.metrics.collision


def test_nv_cost_increase_is_the_nvs_own_cost_against_the_free_run():
    """The NV's stage cost with its true weights at t = k dt: zero on its reference and the
    closed-form value off it; the run's increase is that cost minus the free run's."""
    from aimpc_drake.metrics import nv_stage_cost

    sc = load_scenario("C")  # q = (0, 0.5, 0.5), v_ref 16
    v_ref, dt = sc.nvs[0].v_ref, sc.dt_s
    t = np.arange(0, 8.0 + 1e-9, 0.05)
    on_ref = np.column_stack([3.0 + v_ref * t, np.full_like(t, v_ref), np.zeros_like(t)])
    assert nv_stage_cost(sc, t, on_ref) == pytest.approx(0.0, abs=1e-9)
    slow = on_ref.copy()
    slow[:, 1] -= 2.0   # 2 m/s slow and braking at 1 m/s^2 (positions need not be consistent:
    slow[:, 2] = -1.0   # q_s = 0 in C)
    K = int(round(8.0 / dt))
    assert nv_stage_cost(sc, t, slow) == pytest.approx(K * (0.5 * 4.0 + 0.5 * 1.0))
    ego = np.zeros((t.size, 5))
    ego[:, 0] = -100.0
    m = compute_metrics(sc, t, ego, slow[None], np.zeros(t.size), nv_free_travel_m=None,
                        nv_free_cost=(0.0,))
    assert m.nv_cost_increase == pytest.approx((K * 2.5,))
    assert compute_metrics(sc, t, ego, slow[None], np.zeros(t.size), None).nv_cost_increase is None


# ----------------------------------------------------------------------
# Closed loops with K NVs: aiMPC merges into each built-in K-NV scenario with no collision (the 
# per-step wall-clock limit disabled, so the outcome does not depend on the machine's load), and 
# ``aimpc run --json`` gives the single-NV keys with per-NV values as lists.

# A RuntimeWarning here would be a silent NaN (e.g. a division by a zero weight sum).

NO_LIMIT_S = 600.0  # per-step wall-clock limit: never reached, the test is load-independent
# The gap each scenario's aiMPC merge takes (measured, analysis/knv_scenarios.py).
GAPS = {"gap": "between NV 1 and NV 2", "platoon": "between NV 1 and NV 2",
        "two_lanes": "behind NV 1"}


@pytest.fixture(scope="module")
def runs():
    return {name: run_closed_loop(load_scenario(name), "aimpc", backend=TEST_BACKEND,
                                  time_limit_s=NO_LIMIT_S)
            for name in GAPS}


@pytest.mark.parametrize("name", list(GAPS))
def test_aimpc_merges_without_collision(runs, name):
    run = runs[name]
    sc, m = run.scenario, run.metrics
    assert m.merged and not m.ran_off_ramp and m.merge_gap == GAPS[name]
    assert not m.collision and m.nv_collision is False
    assert m.min_gap_m is not None and m.min_gap_m > 0
    assert run.status_counts() == {"optimal": len(run.steps)}
    assert_ego_admissible(run, sc.vehicle)
    # Every pair of same-lane NVs keeps its bodies apart, the left lane is never entered.
    L = sc.vehicle.length_m
    for i, j in enumerate(sc.nv_leaders()):
        if j >= 0:
            assert np.min(run.nv[j, :, 0] - run.nv[i, :, 0]) > L
    assert np.max(run.ego[:, 3]) < 1.5
    # The per-NV logs start where the scenario puts the NVs.
    for spec, x in zip(sc.nvs, run.nv):
        np.testing.assert_allclose(x[0], [spec.offset_m, spec.v0_m_s, 0.0], atol=1e-9)


def test_json_per_nv_fields_are_lists(runs):
    run = runs["platoon"]
    j = run.to_json()
    single = run_closed_loop(load_scenario("A").replace(sim={"duration_s": 0.8}), "aimpc",
                             backend=TEST_BACKEND, time_limit_s=NO_LIMIT_S,
                             hindrance=False).to_json()
    # One schema for every K: the same keys, one entry per NV in ``nvs``.
    assert set(single) == set(j)
    assert set(single["nvs"][0]) == set(j["nvs"][0])
    K = 3
    assert j["n_nv"] == K and [n["lane"] for n in j["nvs"]] == [1, 1, 1]
    assert len(single["nvs"]) == 1 and len(j["nvs"]) == K
    assert [n["index"] for n in j["nvs"]] == [1, 2, 3]
    assert all(len(row) == 4 for n in j["nvs"] for row in n["alpha_history"])
    assert all(len(p["nv_s"]) == K for p in j["trajectory"])
    assert j["merge_slot"] == 1 and j["merge_position"] == "between"
    # The free NVs are the same loop without the ego: hindrance is what the ego cost them.
    # NV 2 fell back to open the gap, NV 1 (ahead of it) was pushed ahead by its keep-out;
    # NV 3 fell back behind NV 2 to keep the distance from which it can stop behind it; all
    # three paid for it in their own cost.
    h = [n["hindrance_m"] for n in j["nvs"]]
    c = [n["cost_increase"] for n in j["nvs"]]
    assert h[1] > 1.0 and h[0] < -1.0 and h[2] > 1.0
    assert c[0] > 1.0 and c[1] > 1.0 and c[2] > 1.0


def test_cli_run_json_knv(capsys):
    # In-process (``cli.main``): the JSON contract is tested, not process start-up (that is
    # tests/test_validation.py's broken-pipe test, a real ``aimpc`` process).
    rc = main(["run", "--scenario", "two_lanes", "--method", "cv", "--backend", TEST_BACKEND,
               "--time-limit", str(NO_LIMIT_S), "--duration", "1.6", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    j = json.loads(out)
    assert j["scenario"] == "two_lanes" and j["n_nv"] == 2
    assert [n["lane"] for n in j["nvs"]] == [1, 2]
    assert j["nvs"][1]["safety"] is None  # the left lane: no conflict
    assert j["steps"] == 4 and not j["collision"]


def test_sweep_grid_on_a_knv_base(tmp_path, capsys):
    """``aimpc sweep --grid`` with a K-NV base scenario: the row is the same closed loop as
    ``run_closed_loop`` (per-NV values as lists), not a failed row."""
    pq = pytest.importorskip("pyarrow.parquet", reason="the sweep extra (pyarrow) is absent")
    grid = tmp_path / "grid.yaml"
    grid.write_text("base: two_lanes\ngrid:\n  ego_speed: [10.0, 11.0]\n"
                    "set:\n  sim.duration_s: 1.6\n")
    # In-process and inline (``--workers 0``): the row comes from the same plain task mapping a
    # pool worker gets (sweep.worker.run_task); the pool itself is tests/sweep/test_sweep.py's.
    rc = main(["sweep", "--grid", str(grid), "--methods", "cv", "--backend", TEST_BACKEND,
               "--time-limit", str(NO_LIMIT_S), "--workers", "0",
               "--out", str(tmp_path / "out"), "--no-plots", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert json.loads(out)["execution"]["failed"] == 0
    rows = pq.read_table(next((tmp_path / "out").glob("*.parquet"))).to_pydict()
    assert rows["status"] == ["ok", "ok"]
    sc = load_scenario("two_lanes").replace(initial={"ego_v0_m_s": 11.0},
                                            sim={"duration_s": 1.6})
    want = run_closed_loop(sc, "cv", backend=TEST_BACKEND, time_limit_s=NO_LIMIT_S).metrics
    i = rows["p.initial.ego_v0_m_s"].index(11.0)
    assert [rows[f"nv_travel_m[{k}]"][i] for k in range(2)] == pytest.approx(
        list(want.nv_travel_m))
    assert rows["nv_travel_m"][i] == pytest.approx(sum(want.nv_travel_m))  # the NVs' total
    assert rows["ego_rms_jerk"][i] == pytest.approx(want.ego_rms_jerk)
