"""The authors' scenario as a built-in (``hil``), driven by a recorded human NV (replay)."""

import numpy as np
import pytest

from aimpc_drake.humans.hil_log import read_log
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.systems.nv_replay import read_recording, replay_initial_state
from tests.humans.test_hil_log import VENDORED


def test_hil_scenario_maps_the_logs():
    sc = load_scenario("hil")
    # the ego's lane ends 10 m before the truck at 50 m (the authors' stop line)
    assert sc.road.ramp_end_m == pytest.approx(50.0 - 10.0)
    assert sc.initial.ego_v0_m_s < 5 and 3 <= sc.nvs[0].v_ref <= 9   # the logs' slow speeds


def _human_scenario(tmp_path):
    log = read_log(VENDORED / "expt4" / "ae1.txt")
    # from 1 s after the launch (its transient exceeds this project's car's admissible command)
    path = log.write_csv(tmp_path / "human.csv", start_s=log.first_moving_s(0.5) + 1.0)
    rec = read_recording(path)
    sc = load_scenario("hil").replace(
        nv_driver={"model": "replay", "replay_csv": str(path)}, sim={"duration_s": 2.0})
    return rec, sc


def test_a_recorded_human_is_a_replay_nv_of_the_hil_scenario(tmp_path):
    rec, sc = _human_scenario(tmp_path)
    assert rec.t[0] == 0 and np.allclose(np.diff(rec.t), 0.05) and rec.t[-1] > 2.0
    assert sc.nv_driver.model == "replay"
    assert replay_initial_state(sc)[1] == pytest.approx(rec.v[0])


@pytest.mark.slow
def test_a_recorded_human_drives_the_hil_scenario(tmp_path):
    rec, sc = _human_scenario(tmp_path)
    run = run_closed_loop(sc, "cv", hindrance=False)
    ok = run.t <= rec.t[-1]
    # the human's speed is followed (the replay driver's drift correction holds the position
    # to about a metre against ticks that CARLA logged with up to 10 m/s^2 of noise)
    np.testing.assert_allclose(run.nv[0][ok, 1], np.interp(run.t[ok], rec.t, rec.v), atol=0.3)
    drift = run.nv[0][ok, 0] - np.interp(run.t[ok], rec.t, rec.s)
    assert np.ptp(drift) < 1.5
    assert set(run.to_json()["nvs"][0]["nv_status_counts"]) <= {"replay", "replay_end"}
