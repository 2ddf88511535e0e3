"""The NV's QCQP following a leader NV (K NVs): K = 1 unchanged, the follow rows
hold when they can and are minimally violated when they cannot, the LeafSystem's port."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from aimpc_drake.formulations.nv_qcqp import STATUS_OPTIMAL, NvQcqp
from aimpc_drake.params import NvMpcParams, VehicleParams, load_scenario
from aimpc_drake.systems.nv_controller import NvQcqpController
from aimpc_drake.systems.nv_plant import NvPlant

VEH = VehicleParams()
FAR_EGO = np.array([-1e4, 0.0, 0.0, -10.0, 0.0])
NEAR_EGO = np.array([13.0, 12.0, 0.0, 0.9, 0.1])  # entering the NV's lane ahead of it


def make(leader, q=(0.0, 1.0, 0.0)):
    return NvQcqp(VEH, NvMpcParams(), 16.0, 0.0, 1, q=q, leader=leader)


@pytest.mark.parametrize("q", [(0.0, 1.0, 0.0), (0.0, 0.5, 0.5), (1 / 3, 1 / 3, 1 / 3)])
@pytest.mark.parametrize("ego", [FAR_EGO, NEAR_EGO])
def test_far_leader_changes_nothing(q, ego):
    """A leader far ahead leaves the rows slack: the same plan as the paper's NV (K = 1)."""
    x0 = np.array([0.0, 12.0, 0.5])
    plain = make(False, q).solve(x0, 0.0, ego)
    led = make(True, q).solve(x0, 0.0, ego, leader_state0=[200.0, 12.0, 0.0])
    assert plain.status == led.status == STATUS_OPTIMAL
    np.testing.assert_allclose(led.u, plain.u, atol=1e-6)


def test_without_leader_state_no_rows():
    x0 = np.array([0.0, 12.0, 0.0])
    plain = make(False).solve(x0, 0.0, FAR_EGO)
    for lead in (None, [np.nan, 12.0, 0.0]):
        sol = make(True).solve(x0, 0.0, FAR_EGO, leader_state0=lead)
        np.testing.assert_allclose(sol.u, plain.u, atol=1e-6)


def test_close_leader_is_followed():
    """The NV wants 16 m/s; its leader drives 10 m/s 11 m ahead: the plan keeps L + gap behind
    the leader's constant-speed projection, and the rows bind (it would pass them otherwise)."""
    q = make(True)
    x0 = np.array([0.0, 14.0, 0.0])
    lead = np.array([11.0, 10.0, 0.0])
    free = make(False).solve(x0, 0.0, FAR_EGO)
    sol = q.solve(x0, 0.0, FAR_EGO, leader_state0=lead)
    assert sol.status == STATUS_OPTIMAL
    allowed = lead[0] + lead[1] * 0.4 * np.arange(1, 4) - (VEH.length_m + 3.0)
    assert np.all(sol.states[1:, 0] <= allowed + 1e-5)
    assert np.any(free.states[1:, 0] > allowed + 0.1)       # the rows did something
    assert q.follow_violation(sol.states) <= 1e-5


def test_unavoidable_violation_is_minimal():
    """Too close to stop behind the spacing: the softened rows give full braking (the least
    violation), never an infeasible problem."""
    q = make(True)
    sol = q.solve([0.0, 14.0, 0.0], 0.0, FAR_EGO, leader_state0=[8.0, 10.0, 0.0])
    assert sol.status == STATUS_OPTIMAL
    np.testing.assert_allclose(sol.u, VEH.u_min_m_s2, atol=1e-4)
    assert q.follow_violation(sol.states) > 0


def test_controller_leader_port_from_scenario():
    sc = load_scenario("platoon")
    names = [[p.get_name() for p in (NvQcqpController.from_scenario(sc, nv=i).GetInputPort(n)
                                     for n in ("nv_state", "ego_state"))] for i in range(3)]
    assert names[0] == ["nv_state", "ego_state"]
    assert not NvQcqpController.from_scenario(sc, nv=0).HasInputPort("leader_state")
    for i in (1, 2):
        c = NvQcqpController.from_scenario(sc, nv=i)
        assert c.GetInputPort("leader_state").size() == 3
        assert c.qcqp.q == sc.nvs[i].q and c.qcqp.leader
    # K = 1 scenario: the paper's NV, no leader port.
    assert not NvQcqpController.from_scenario(load_scenario("A")).HasInputPort("leader_state")


def test_follower_never_hits_a_braking_leader():
    """Closed loop of two NVs (Simulator): the leader brakes to a stop, the follower (which
    wants 16 m/s) stays behind; their bodies never overlap and it ends at least L + gap - 0.5 m
    behind."""
    sc = load_scenario("platoon")
    b = DiagramBuilder()
    lead = b.AddSystem(NvPlant(VEH, [20.0, 12.0, 0.0], name="lead"))
    brake = b.AddSystem(ConstantVectorSource([-2.0]))
    b.Connect(brake.get_output_port(0), lead.GetInputPort("u"))
    fol = b.AddSystem(NvPlant(VEH, [0.0, 14.0, 0.0], name="follower"))
    ctrl = b.AddSystem(NvQcqpController(VEH, NvMpcParams(), 16.0, 1, sc.dt_s,
                                        q=(0.0, 1.0, 0.0), leader=True))
    far = b.AddSystem(ConstantVectorSource(FAR_EGO))
    b.Connect(far.get_output_port(0), ctrl.GetInputPort("ego_state"))
    b.Connect(fol.GetOutputPort("state"), ctrl.GetInputPort("nv_state"))
    b.Connect(lead.GetOutputPort("state"), ctrl.GetInputPort("leader_state"))
    b.Connect(ctrl.GetOutputPort("u"), fol.GetInputPort("u"))
    logs = [LogVectorOutput(p.GetOutputPort("state"), b, 0.05) for p in (lead, fol)]
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(6.0)   # the leader stops after 6 s (a floor at v = 0 is not modelled)
    ctx = sim.get_context()
    sl, sf = (lg.FindLog(ctx).data()[0] for lg in logs)
    assert np.min(sl - sf) > VEH.length_m
    assert sl[-1] - sf[-1] >= VEH.length_m + 3.0 - 0.5
