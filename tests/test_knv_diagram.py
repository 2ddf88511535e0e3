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
def test_single_nv_diagram_keeps_its_names(method):
    loop = build_closed_loop(load_scenario("A"), method, TEST_BACKEND)
    n = names(loop)
    assert {"nv_plant", "nv_controller"} <= n
    assert not any(x.endswith("_mux") or x.startswith("nv_plant_") for x in n)
    assert ("nv_weight_estimator" in n) == (method == "aimpc")
    assert loop.ego_controller.GetInputPort("nv_state").size() == 3
    assert loop.nv_plants == (loop.nv_plant,)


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
    for plant, spec in zip(loop.nv_plants, sc.nv_specs()):
        x = plant.GetOutputPort("state").Eval(plant.GetMyContextFromRoot(ctx))
        np.testing.assert_allclose(x, [spec.offset_m, spec.v0_m_s, 0.0])


def test_knv_fixed_weights_and_cv_have_no_estimators():
    sc = load_scenario("platoon")
    oracle = build_closed_loop(sc, "oracle", TEST_BACKEND)
    assert not any(x.startswith("nv_weight_estimator") for x in names(oracle))
    src = oracle.diagram.GetSubsystemByName("fixed_nv_weights")
    np.testing.assert_allclose(src.get_output_port(0).Eval(src.CreateDefaultContext()),
                               np.concatenate([n.q for n in sc.nv_specs()]))
    cv = build_closed_loop(sc, "cv", TEST_BACKEND)
    assert "nv_alpha_mux" not in names(cv) and "fixed_nv_weights" not in names(cv)


def test_knv_refuses_other_drivers_and_meshcat_in_one_line():
    sc = load_scenario("gap")
    with pytest.raises(ValueError, match="allowed qcqp") as exc:
        build_closed_loop(sc.replace(nv_driver={"model": "idm"}), "aimpc", TEST_BACKEND)
    assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="Meshcat shows one NV only"):
        build_closed_loop(sc, "aimpc", TEST_BACKEND, meshcat=object())
