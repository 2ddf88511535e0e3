"""The closed-loop diagram grows with K: one plant, controller and estimator per NV,
built by build_closed_loop, unique names, stacked ports into the ego controller; K = 1 keeps
the paper's diagram."""

from __future__ import annotations

import numpy as np
import pytest

from aimpc_drake.diagram import build_closed_loop
from aimpc_drake.params import load_scenario

from tests.helpers import TEST_BACKEND


def names(loop):
    return {s.get_name() for s in loop.diagram.GetSystems()}


def wiring(loop):
    """{(destination system, input port name): (source system, output port name)}."""
    out = {}
    for (dst, i), (src, o) in loop.diagram.connection_map().items():
        out[(dst.get_name(), dst.get_input_port(i).get_name())] = (
            src.get_name(), src.get_output_port(o).get_name())
    return out


@pytest.mark.parametrize("method", ["aimpc", "nonadaptive", "cv"])
def test_one_nv_is_the_same_diagram_with_one_nv(method):
    """K = 1 is K: the paper's loop has the names, muxes and ports of any K."""
    loop = build_closed_loop(load_scenario("A"), method, TEST_BACKEND)
    n = names(loop)
    assert {"nv_plant_1", "nv_controller_1", "nv_states_mux"} <= n
    assert not any(x in n for x in ("nv_plant", "nv_controller", "nv_plant_2"))
    assert ("nv_weight_estimator_1" in n) == (method == "aimpc")
    assert ("nv_alpha_mux" in n) == (method == "aimpc")
    assert loop.ego_controller.GetInputPort("nv_state").size() == 3
    assert len(loop.nv_plants) == len(loop.nv_controllers) == loop.n_nv == 1


@pytest.mark.parametrize("name, K", [("gap", 2), ("platoon", 3), ("two_lanes", 2)])
def test_knv_diagram_shape(name, K):
    sc = load_scenario(name)
    loop = build_closed_loop(sc, "aimpc", TEST_BACKEND)
    n = names(loop)
    for base in ("nv_plant", "nv_controller", "nv_weight_estimator"):
        assert {f"{base}_{i + 1}" for i in range(K)} <= n and base not in n
    assert {"nv_states_mux", "nv_alpha_mux"} <= n
    ctrl = loop.ego_controller
    assert ctrl.K == K and ctrl.GetInputPort("nv_state").size() == 3 * K
    assert ctrl.GetInputPort("alpha").size() == 3 * K
    assert ctrl.GetOutputPort("nv_plan").size() == 3 * K * (sc.ego_mpc.N + 1)
    w = wiring(loop)
    assert w[("ego_controller", "nv_state")] == ("nv_states_mux", "y0")
    assert w[("ego_controller", "alpha")] == ("nv_alpha_mux", "y0")
    for i in range(K):
        assert w[(f"nv_controller_{i + 1}", "nv_state")] == (f"nv_plant_{i + 1}", "state")
        assert w[(f"nv_plant_{i + 1}", "u")] == (f"nv_controller_{i + 1}", "u")
        assert w[(f"nv_weight_estimator_{i + 1}", "nv_state")] == (f"nv_plant_{i + 1}", "state")
        lead = sc.nv_leaders()[i]
        key = (f"nv_controller_{i + 1}", "leader_state")
        if lead >= 0:
            assert w[key] == (f"nv_plant_{lead + 1}", "state")
        else:
            assert not loop.nv_controllers[i].HasInputPort("leader_state")
    # Initial states: every NV where its spec puts it.
    ctx = loop.diagram.CreateDefaultContext()
    for plant, spec in zip(loop.nv_plants, sc.nvs):
        x = plant.GetOutputPort("state").Eval(plant.GetMyContextFromRoot(ctx))
        np.testing.assert_allclose(x, [spec.offset_m, spec.v0_m_s, 0.0])


def test_knv_fixed_weights_and_cv_have_no_estimators():
    sc = load_scenario("platoon")
    oracle = build_closed_loop(sc, "oracle", TEST_BACKEND)
    assert not any(x.startswith("nv_weight_estimator") for x in names(oracle))
    src = oracle.diagram.GetSubsystemByName("fixed_nv_weights")
    np.testing.assert_allclose(src.get_output_port(0).Eval(src.CreateDefaultContext()),
                               np.concatenate([n.q for n in sc.nvs]))
    cv = build_closed_loop(sc, "cv", TEST_BACKEND)
    assert "nv_alpha_mux" not in names(cv) and "fixed_nv_weights" not in names(cv)


def test_knv_refuses_other_drivers_and_meshcat_in_one_line():
    sc = load_scenario("gap")
    with pytest.raises(ValueError, match="allowed qcqp") as exc:
        build_closed_loop(sc.replace(nv_driver={"model": "idm"}), "aimpc", TEST_BACKEND)
    assert "\n" not in str(exc.value)
    # Meshcat shows every NV (one box and one predicted path per NV).
    from pydrake.geometry import Meshcat
    mc = Meshcat()
    loop = build_closed_loop(sc, "cv", TEST_BACKEND, meshcat=mc)
    assert loop.meshcat_view.GetInputPort("nv_state").size() == 3 * sc.n_nv
    assert mc.HasPath("/cars/nv_1") and mc.HasPath("/cars/nv_2")
