"""Closed loops with K NVs: aiMPC merges into each built-in K-NV scenario with no collision
(the per-step wall-clock limit disabled, so the outcome does not depend on the machine's load),
and ``aimpc run --json`` gives the single-NV keys with per-NV values as lists."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop

from tests.helpers import TEST_BACKEND, assert_ego_admissible

# A RuntimeWarning here would be a silent NaN (e.g. a division by a zero weight sum).
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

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
    # both paid for it in their own cost, NV 3 (18 m behind NV 2) did not.
    h = [n["hindrance_m"] for n in j["nvs"]]
    c = [n["cost_increase"] for n in j["nvs"]]
    assert h[1] > 1.0 and h[0] < -1.0 and abs(h[2]) < 0.1
    assert c[0] > 1.0 and c[1] > 1.0 and abs(c[2]) < 1e-6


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
