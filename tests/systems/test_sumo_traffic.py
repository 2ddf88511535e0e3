"""SUMO traffic (``aimpc sumo --flow``): the slot choice, a short run's observed cars and JSON,
and the refusals.  Needs the optional extra ``pip install -e ".[sumo]"``; skipped without it."""

import json

import numpy as np
import pytest

pytest.importorskip("libsumo", reason='SUMO is not installed: pip install -e ".[sumo]"')

from aimpc_drake.cli import main  # noqa: E402
from aimpc_drake.cosim import run_sumo_traffic, traffic_scenario  # noqa: E402
from aimpc_drake.diagram import SumoNv, check_loop  # noqa: E402
from aimpc_drake.params import load_scenario  # noqa: E402
from aimpc_drake.systems.sumo_traffic import phantom_states, select_slots  # noqa: E402

from tests.cli.test_cli import FIELDS  # noqa: E402
from tests.helpers import TEST_BACKEND  # noqa: E402

A = load_scenario("A")


def test_slots_are_the_nearest_leaders_and_followers_front_to_back():
    cars = [(1, 130.0), (2, 60.0), (3, 20.0), (4, -5.0), (5, -40.0), (6, -400.0)]
    assert select_slots(10.0, cars, 2, 150.0) == [3, 4]
    assert select_slots(10.0, cars, 3, 150.0) == [2, 3, 4]
    assert select_slots(10.0, cars, 4, 150.0) == [2, 3, 4, 5]
    assert select_slots(10.0, cars, 1, 150.0) == [3]          # the nearest, either side
    assert select_slots(2.0, cars, 1, 150.0) == [4]
    # out of range or absent: phantoms, ahead ones in front, behind ones at the back
    assert select_slots(10.0, [(6, -400.0)], 2, 150.0) == [None, None]
    assert select_slots(10.0, [(2, 60.0)], 4, 150.0) == [None, 2, None, None]
    far = phantom_states(np.array([10.0, 12.0, 0.0, 0.0, 0.0]), [None, 2, None, None], 4, 300.0)
    assert set(far) == {0, 2, 3}
    assert far[0][0] == 310.0 and far[2][0] == -290.0 and far[3][0] == -340.0
    assert all(x[1] == 12.0 and x[2] == 0.0 for x in far.values())


def test_short_flow_run_observes_the_nearest_cars_and_reports_sumo():
    """A 2 s merge into 1800 veh/h (seed 1): the two slots hold real cars, the leader ahead of
    the ego and the follower behind it (up to the one SUMO step, 0.1 s, the choice lags); the
    follower overtakes the ego at 1.25 s and moves into the leader slot, a new follower into
    its slot; the JSON carries SUMO's and our measures."""
    res = run_sumo_traffic(A.replace(sumo={"seed": 1}), "cv", 1800, backend=TEST_BACKEND,
                           duration_s=2.0)
    ids = res.nv_identity
    assert ids.shape == (len(res.t), 2) and np.all(ids >= 0)   # real cars, no phantom
    lag = 0.1 * np.max(np.abs(res.nv[:, :, 1] - res.ego[None, :, 1]))
    assert np.all(res.nv[0, :, 0] >= res.ego[:, 0] - lag)
    assert np.all(res.nv[1, :, 0] < res.ego[:, 0] + lag)
    change = np.flatnonzero(np.any(ids[1:] != ids[:-1], axis=1))
    assert len(change) == 1
    before, after = ids[change[0]], ids[change[0] + 1]
    assert after[0] == before[1] and after[1] not in before
    gap = res.nv[0, :, 0] - res.nv[1, :, 0]
    assert np.all(gap > A.vehicle.length_m)                    # two cars, front to back
    d = json.loads(json.dumps(res.to_json()))
    assert FIELDS <= set(d) and d["n_nv"] == 2 and d["nv_model"] == "sumo-krauss"
    s = d["sumo"]
    assert s["flow_veh_h"] == 1800 and s["observed_nvs"] == 2 and s["seed"] == 1
    assert s["steps"] == 20 and s["ego_collisions"] == 0 and s["collisions"] == 0
    assert s["cars_inserted"] > 40                             # 66 s x 2 lanes x 0.5 veh/s
    assert s["observed"]["cars"] == len(np.unique(ids)) and not s["observed"]["collision"]
    assert set(s["ssm"]) == {"conflicts", "min_ttc_s", "max_drac_m_s2", "pet_s",
                             "min_space_gap_m", "min_time_gap_s"}


@pytest.mark.parametrize("argv,needle", [
    (["--flow", "0"], "--flow '0'"),
    (["--flow", "12.5"], "whole number"),
    (["--flow", "lots"], "whole number"),
    (["--flow", "1200", "--nvs", "0"], "--nvs '0'"),
    (["--flow", "1200", "--nvs", "7"], "--nvs '7'"),
    (["--flow", "1200", "--method", "oracle"], "oracle"),
    (["--flow", "1200", "--method", "contingency"], "contingency"),
    (["--nvs", "2"], "needs --flow"),
    (["--flow", "1200", "--nv-offset", "5"], "--nv-offset"),
])
def test_bad_flow_input_is_one_line_exit_2(capsys, argv, needle):
    assert main(["sumo", *argv, "--backend", TEST_BACKEND]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_traffic_refusals_in_the_builder():
    sc = traffic_scenario(A, 3)
    assert sc.n_nv == 3 and {n.lane for n in sc.nvs} == {A.road.nv_lane}
    with pytest.raises(ValueError, match="oracle"):
        check_loop(sc, "oracle", SumoNv(flow_veh_h=800))
    with pytest.raises(ValueError, match="--flow"):
        check_loop(sc, "cv", SumoNv())                  # K = 3 needs traffic
    with pytest.raises(ValueError, match="whole number"):
        SumoNv(flow_veh_h=-5)
