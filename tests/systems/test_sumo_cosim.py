"""SUMO co-simulation: the shipped network, the SumoCoSim system, short co-simulated merges.

Needs the optional extra ``pip install -e ".[sumo]"`` (``.ci/run`` installs it); skipped
without it.
"""

import json
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("libsumo", reason='SUMO is not installed: pip install -e ".[sumo]"')
sumolib = pytest.importorskip("sumolib", reason='SUMO is not installed: pip install -e ".[sumo]"')

from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput  # noqa: E402

from aimpc_drake.cli import main  # noqa: E402
from aimpc_drake.cosim import parse_ssm, simulate_with_sumo  # noqa: E402
from aimpc_drake.diagram import SumoNv, build_closed_loop  # noqa: E402
from aimpc_drake.metrics import compute_metrics  # noqa: E402
from aimpc_drake.params import RoadParams, load_scenario  # noqa: E402
from aimpc_drake.safety_measures import safety_measures  # noqa: E402
from aimpc_drake.solvers import BACKENDS  # noqa: E402
from aimpc_drake.sumo import network  # noqa: E402
from aimpc_drake.systems.ego_plant import EgoPlant  # noqa: E402
from aimpc_drake.systems.sumo_cosim import EGO_ID, NV_ID, SumoCoSim, libsumo_module  # noqa: E402

from tests.cli.test_cli import FIELDS  # noqa: E402
from tests.helpers import TEST_BACKEND  # noqa: E402

A = load_scenario("A")
ls = libsumo_module()


def _lanes(net_path):
    net = sumolib.net.readNet(str(net_path))
    return {(e.getID(), ln.getIndex()): (round(ln.getLength(), 6),
                                          [tuple(round(c, 6) for c in p) for p in ln.getShape()])
            for e in net.getEdges() for ln in e.getLanes()}


def test_shipped_network_is_current_and_rebuildable(tmp_path):
    """The plain files and the pre-built net are what ``python -m aimpc_drake.sumo.network``
    makes (rebuild them with it when the geometry changes)."""
    road = RoadParams()
    for suffix, text in network.plain_files(road.ramp_end_m, road.lane_width_m).items():
        assert (network.PACKAGE_DIR / f"{network.STEM}{suffix}").read_text() == text
    rebuilt = network.build(tmp_path, road.ramp_end_m, road.lane_width_m)
    shipped = network.PACKAGE_DIR / f"{network.STEM}.net.xml"
    assert network.network_for(road) == shipped
    assert _lanes(rebuilt) == _lanes(shipped)


def test_network_geometry_is_our_road():
    road = RoadParams()
    net = sumolib.net.readNet(str(network.network_for(road)))
    merge = net.getEdge("merge")
    assert merge.getLaneNumber() == 3
    for lane in merge.getLanes():  # x = s from the ramp junction to the end of the ramp
        (x0, y0), (x1, y1) = lane.getShape()[0], lane.getShape()[-1]
        assert (x0, x1) == pytest.approx((network.MERGE_START_X_M, road.ramp_end_m))
        assert y0 == y1 == pytest.approx(network.lane_y(lane.getIndex(), road))
    down = net.getEdge("main_down")
    assert down.getLaneNumber() == 2
    assert down.getLanes()[0].getShape()[0][0] == pytest.approx(road.ramp_end_m)
    # The acceleration lane ends: no connection from merge lane 0 onwards.
    assert not merge.getLanes()[0].getOutgoing()
    assert {c.getToLane().getIndex() for c in merge.getLanes()[1].getOutgoing()} == {0}
    # Another geometry is built on demand (not the shipped file).
    other = network.network_for(RoadParams(ramp_end_m=120.0))
    assert other != network.network_for(road) and other.exists()
    assert sumolib.net.readNet(str(other)).getEdge("merge").getLanes()[0].getShape()[-1][0] \
        == pytest.approx(120.0)


def test_sumo_cosim_ports():
    s = SumoCoSim.from_scenario(A, "krauss")
    ins = {s.get_input_port(i).get_name(): s.get_input_port(i).size()
           for i in range(s.num_input_ports())}
    outs = {s.get_output_port(i).get_name(): s.get_output_port(i).size()
            for i in range(s.num_output_ports())}
    assert ins == {"ego_state": 5, "ego_command": 2}
    assert outs == {"nv_state": 3, "nv_status": 3, "sumo_stats": 2}
    for i in range(s.num_input_ports()):
        for o in range(s.num_output_ports()):
            assert not s.HasDirectFeedthrough(i, o)
    with pytest.raises(ValueError, match="allowed for sumo krauss, idm"):
        SumoCoSim.from_scenario(A, "qcqp")


@pytest.mark.parametrize("nv_model", ["krauss", "idm"])
def test_aimpc_sumo_merges_without_collision(capsys, nv_model):
    rc = main(["sumo", "--scenario", "A", "--nv-model", nv_model, "--backend", TEST_BACKEND,
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert FIELDS <= set(d)
    assert d["nv_model"] == f"sumo-{nv_model}"
    assert d["merged"] and not d["collision"]
    assert d["sumo"]["collisions"] == 0 and d["sumo"]["steps"] == 80
    assert (d["nvs"][0]["safety"]["min_time_headway_s"] > 0
            and d["nvs"][0]["safety"]["ramp_margin_m"] > 0)
    assert d["sumo"]["ssm"]["conflicts"] >= 1   # SUMO's SSM device saw the encounter
    assert d["nvs"][0]["nv_status_counts"] == {"sumo": 21}


def test_sumo_ego_follows_our_plant_and_nv_state_is_sumos():
    """SUMO's ego is where our EgoPlant is (longitudinally and laterally, on the sublane
    model), and the NV state the controller sees is SUMO's at each step."""
    loop = build_closed_loop(A, "cv", TEST_BACKEND, sumo=SumoNv("krauss"))
    sim = Simulator(loop.diagram)
    ctx = sim.get_mutable_context()
    sim.Initialize()
    L, h = A.vehicle.length_m, A.sumo.step_s
    errs_s, errs_y, errs_nv, lanes = [], [], [], set()
    try:
        for k in range(1, 61):
            sim.AdvanceTo(k * h)
            ego = loop.ego_plant.get_output_port(0).Eval(loop.ego_plant.GetMyContextFromRoot(ctx))
            x, y = ls.vehicle.getPosition(EGO_ID)
            errs_s.append(abs(x - 0.5 * L - ego[0]))
            errs_y.append(abs(y - network.lane_y(ego[3], A.road)))
            lanes.add(ls.vehicle.getLaneIndex(EGO_ID))
            nv = loop.sumo.GetOutputPort("nv_state").Eval(
                loop.sumo.GetMyContextFromRoot(ctx))
            errs_nv.append(abs(nv[0] - (ls.vehicle.getPosition(NV_ID)[0] - 0.5 * L)))
    finally:
        loop.sumo.close()
    # Exact but in the steps that start at a controller update: SUMO reads the command held
    # before it (Drake's simultaneous updates), a few millimetres for one step.
    assert np.median(errs_s) < 1e-5 and np.median(errs_y) < 1e-5
    assert max(errs_s) < 0.01 and max(errs_y) < 0.03  # < the 0.1 m sublane resolution
    assert max(errs_nv) < 1e-9
    assert lanes == {0, 1}   # the ego changed lane in SUMO as commanded by ours


def _scripted(ego_x0, ego_u, nv_offset, nv_v0, duration, ssm_file=None, sigma=0.0):
    """SUMO NV (Krauss) and an ego plant under a constant command (no controller)."""
    sc = A.replace(initial={"nv_offset_m": nv_offset, "nv_v0_m_s": nv_v0,
                            "ego_v0_m_s": ego_x0[1]}, sumo={"krauss_sigma": sigma},
                   nv_mpc={"v_ref_m_s": nv_v0})
    b = DiagramBuilder()
    ego = b.AddSystem(EgoPlant(sc.vehicle, np.asarray(ego_x0, float)))
    u = b.AddSystem(ConstantVectorSource(np.asarray(ego_u, float)))
    sumo = b.AddSystem(SumoCoSim.from_scenario(sc, "krauss", ssm_file=ssm_file))
    b.Connect(u.get_output_port(0), ego.get_input_port(0))
    b.Connect(ego.get_output_port(0), sumo.GetInputPort("ego_state"))
    b.Connect(u.get_output_port(0), sumo.GetInputPort("ego_command"))
    logs = {"ego": LogVectorOutput(ego.get_output_port(0), b, 0.05),
            "nv": LogVectorOutput(sumo.GetOutputPort("nv_state"), b, 0.05),
            "stats": LogVectorOutput(sumo.GetOutputPort("sumo_stats"), b, 0.1)}
    sim = simulate_with_sumo(b.Build(), sumo, duration)
    out = {k: lg.FindLog(sim.get_context()) for k, lg in logs.items()}
    return sc, out["ego"].sample_times(), out["ego"].data().T, out["nv"].data().T, \
        out["stats"].data().T


def test_unsafe_lane_change_beside_the_nv_collides_in_sumo():
    sc, t, ego, nv, stats = _scripted([0, 12, 0, 0, 0], [0, 1], 0.0, 12.0, 3.0)
    assert stats[-1, 0] > 0                       # SUMO reports the collision ...
    assert compute_metrics(sc, t, ego, nv[None], np.zeros(t.size), None).collision  # ... and so do we


def test_ttc_agrees_with_sumos_ssm_device():
    """A constant-speed ego cuts in 15 m ahead of a faster NV: our TTC, counted from when the
    ego's centre is in the NV's lane (SUMO's lane assignment), matches the SSM device's."""
    with tempfile.TemporaryDirectory() as tmp:
        ssm_file = Path(tmp) / "ssm.xml"
        sc, t, ego, nv, stats = _scripted([0, 10, 0, 0, 0], [0, 1], -15.0, 14.0, 6.0, ssm_file)
        ssm = parse_ssm(ssm_file)
    assert stats[-1, 0] == 0
    ours = safety_measures(sc, t, ego, nv, in_lane_above=0.5)
    assert ssm["min_ttc_s"] is not None and ours.min_ttc_s is not None
    # SSM writes two decimals (measured: ours 1.025 s and 1.951 m/s^2, SSM 1.02 and 1.95).
    assert ours.min_ttc_s == pytest.approx(ssm["min_ttc_s"], abs=0.05)
    assert ours.max_drac_m_s2 == pytest.approx(ssm["max_drac_m_s2"], abs=0.05)
    # Counted from the body's overlap (our default) TTC can only be smaller or equal.
    assert safety_measures(sc, t, ego, nv).min_ttc_s <= ours.min_ttc_s + 1e-12


def _nv_log(loop, duration, setup=None):
    sim = simulate_with_sumo(loop.diagram, loop.sumo, duration, setup)
    return loop.loggers["nv_1"].FindLog(sim.get_context()).data().T


def test_initial_states_set_in_the_context_equal_a_fresh_build():
    """ClosedLoop.set_initial_states re-runs a built SUMO loop from another NV start."""
    fresh = _nv_log(build_closed_loop(A.replace(initial={"nv_offset_m": -5.0}), "cv",
                                      TEST_BACKEND, sumo=SumoNv("krauss")), 2.0)
    loop = build_closed_loop(A, "cv", TEST_BACKEND, sumo=SumoNv("krauss"))
    x_ego0 = np.array([0.0, 10.0, 0.0, 0.0, 0.0])
    reset = _nv_log(loop, 2.0, lambda ctx: loop.set_initial_states(ctx, x_ego0, [-5.0, 12, 0]))
    assert reset[0, 0] == pytest.approx(-5.0)
    np.testing.assert_allclose(reset, fresh, atol=1e-9)
    with pytest.raises(ValueError, match="3 finite numbers"):
        loop.sumo.set_state(loop.diagram.CreateDefaultContext(), [0.0, np.nan, 0.0])


def test_sumo_text_says_which_backend_auto_chose(capsys):
    """As `aimpc run` does: with --backend auto the summary names the backend it chose."""
    assert main(["sumo", "--scenario", "A", "--duration", "1.2"]) == 0
    out = capsys.readouterr().out
    chosen = re.search(r"backend auto chose (\S+);", out)
    assert chosen and chosen.group(1) in BACKENDS
    assert f"backend {chosen.group(1)}," in out.splitlines()[0]
