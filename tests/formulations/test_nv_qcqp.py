"""The NV's QCQP (aimpc_drake.formulations.nv_qcqp) and its LeafSystem (aimpc_drake.systems.nv_controller)."""

from __future__ import annotations

import collections

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from aimpc_drake.formulations.nv_qcqp import (
    STATUS_FALLBACK,
    STATUS_OPTIMAL,
    STATUS_SOFT_KEEPOUT,
    NvQcqp,
)
from aimpc_drake.following import follow_margin
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import NvMpcParams, Scenario, VehicleParams, load_scenario
from aimpc_drake.systems.nv_controller import (
    NV_STATUS_FALLBACK,
    NV_STATUS_OPTIMAL,
    NV_STATUS_SOFT_KEEPOUT,
    NvQcqpController,
)
from aimpc_drake.stopping import propagate, stop_command
from aimpc_drake.systems.nv_plant import NvPlant

VEH = VehicleParams()
Q_CASES = [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.5, 0.5), (1 / 3, 1 / 3, 1 / 3),
           (1.0, 0.0, 0.0)]
FAR_EGO = np.array([-40.0, 12.0, 0.0, 0.0, 0.0])   # acceleration lane, no lateral motion


def make(q=(1 / 3, 1 / 3, 1 / 3), v_ref=12.0, s_ref0=0.0, **kw) -> NvQcqp:
    # The keep-out axes these tests were built on (a = 9 m), independent of the tuned default.
    return NvQcqp(VEH, NvMpcParams(ellipse_a_m=9.0), v_ref, s_ref0, 1, q=q, **kw)


def convex_qp_u(q, x0, t0, v_ref, s_ref0, solver) -> np.ndarray:
    """The same NV problem without the keep-out, written independently (symbolic) as a QP."""
    p = NvMpcParams(ellipse_a_m=9.0)
    m = DiscreteModels.build(VEH, p.dt_s)
    Ad, Bd = m.Ad_nv, m.Bd_nv[:, 0]
    prog = MathematicalProgram()
    u = prog.NewContinuousVariables(p.T, "u")
    x = [list(map(float, x0))]
    Ad, Bd = Ad.tolist(), Bd.tolist()  # plain Python floats: a symbolic rollout, no numpy ufuncs
    cost = 0.0
    for i in range(p.T):
        prog.AddLinearConstraint(u[i] >= VEH.u_min_m_s2)
        prog.AddLinearConstraint(u[i] <= VEH.m1_1_s * x[i][1] + VEH.b1_m_s2)
        prog.AddLinearConstraint(u[i] <= VEH.m2_1_s * x[i][1] + VEH.b2_m_s2)
        x.append([sum(Ad[r][c] * x[i][c] for c in range(3)) + Bd[r] * u[i] for r in range(3)])
        prog.AddLinearConstraint(x[i + 1][1] >= 0)
        prog.AddLinearConstraint(x[i + 1][1] <= VEH.v_max_m_s)
        s_ref = s_ref0 + v_ref * (t0 + (i + 1) * p.dt_s)
        cost = cost + (q[0] * (x[i + 1][0] - s_ref) ** 2 + q[1] * (x[i + 1][1] - v_ref) ** 2
                       + q[2] * x[i + 1][2] ** 2)
    prog.AddQuadraticCost(cost, is_convex=True)   # a sum of squares: convex by construction
    opts = SolverOptions()
    if solver is OsqpSolver:
        for k, v in (("eps_abs", 1e-10), ("eps_rel", 1e-10), ("max_iter", 100000)):
            opts.SetOption(OsqpSolver.id(), k, v)
    result = solver().Solve(prog, None, opts)
    assert result.is_success()
    return result.GetSolution(u)


def check_admissible(sol) -> None:
    v = sol.states[:-1, 1]
    assert np.all(sol.u >= VEH.u_min_m_s2 - 1e-6)
    assert np.all(sol.u <= VEH.m1_1_s * v + VEH.b1_m_s2 + 1e-6)
    assert np.all(sol.u <= VEH.m2_1_s * v + VEH.b2_m_s2 + 1e-6)
    assert np.all(sol.states[1:, 1] >= -1e-6)
    assert np.all(sol.states[1:, 1] <= VEH.v_max_m_s + 1e-6)


# --------------------------------------------------------------------------- keep-out inactive
@pytest.mark.parametrize("q", Q_CASES)
@pytest.mark.parametrize("solver", [ClarabelSolver, OsqpSolver])
@pytest.mark.parametrize("x0, t0", [([3.0, 10.0, 0.0], 0.0), ([50.0, 13.5, -1.0], 4.4),
                                    ([20.0, 16.5, 2.5], 1.2)])
def test_far_ego_equals_convex_qp(q, solver, x0, t0):
    qp = make(q, v_ref=12.0, s_ref0=1.5)
    sol = qp.solve(x0, t0, FAR_EGO)
    assert sol.status == STATUS_OPTIMAL and not sol.keepout_active
    ref = convex_qp_u(q, x0, t0, 12.0, 1.5, solver)
    np.testing.assert_allclose(sol.u, ref, atol=1e-5)
    assert sol.u0 == sol.u[0]
    np.testing.assert_allclose(sol.states[0], x0)


@pytest.mark.parametrize("v0", [5.0, 16.0, 18.0, 25.0])   # line 1 binds below 17.4 m/s, line 2 above
def test_far_ego_hits_admissibility_bound(v0):
    """Far below v_ref with q_v = 1: admissibility binds at every step (known answer u = u_max(v))."""
    qp = make((0.0, 1.0, 0.0), v_ref=35.0)
    sol = qp.solve([0.0, v0, 0.0], 0.0, FAR_EGO)
    assert sol.status == STATUS_OPTIMAL
    np.testing.assert_allclose(sol.u, [VEH.u_max(v) for v in sol.states[:-1, 1]], atol=1e-6)
    check_admissible(sol)


# --------------------------------------------------------------------------- weights
def test_speed_weight_accelerates_below_reference():
    sol = make((0.0, 1.0, 0.0)).solve([0.0, 10.0, 0.0], 0.0, FAR_EGO)
    assert sol.u0 > 1.0
    assert sol.states[-1, 1] > 10.5


def test_acceleration_weight_keeps_acceleration_small():
    sol = make((0.0, 0.0, 1.0)).solve([0.0, 10.0, 0.0], 0.0, FAR_EGO)
    assert np.max(np.abs(sol.states[:, 2])) < 1e-6
    assert np.max(np.abs(sol.u)) < 1e-6
    aggressive = make((0.0, 1.0, 0.0)).solve([0.0, 10.0, 0.0], 0.0, FAR_EGO)
    assert np.max(np.abs(aggressive.states[:, 2])) > 1.0


def test_position_weight_tracks_schedule():
    """Behind its schedule (s_ref0 = 5 m ahead) with q_s = 1 the NV speeds up."""
    sol = make((1.0, 0.0, 0.0), s_ref0=5.0).solve([0.0, 12.0, 0.0], 0.0, FAR_EGO)
    assert sol.u0 > 1.0


# --------------------------------------------------------------------------- keep-out active
CUT_IN_EGO = np.array([8.3, 12.0, 0.0, 0.6, 0.25])   # just ahead, moving into the NV's lane


@pytest.mark.parametrize("q", Q_CASES[:4])
def test_cut_in_ahead_satisfies_keepout_and_brakes(q):
    qp = make(q)
    x0 = np.array([0.0, 12.0, 0.0])
    sol = qp.solve(x0, 0.0, CUT_IN_EGO)
    assert sol.status == STATUS_OPTIMAL, sol.detail
    assert sol.keepout_active
    s_e = CUT_IN_EGO[0] + CUT_IN_EGO[1] * 0.4 * np.arange(1, 4)
    l_e = CUT_IN_EGO[3] + CUT_IN_EGO[4] * 0.4 * np.arange(1, 4)
    ell = (sol.states[1:, 0] - s_e) ** 2 / 9.0 ** 2 + (1.0 - l_e) ** 2 / 0.8 ** 2
    assert np.all(ell >= 1.0 - 1e-6), ell
    assert np.all(sol.states[1:, 0] < s_e)          # stays behind the ego
    free = make(q).solve(x0, 0.0, FAR_EGO)
    assert sol.u0 < -0.5 and sol.u0 < free.u0 - 0.5  # brakes, unlike the undisturbed NV
    check_admissible(sol)
    # the plan is the exact rollout of its controls
    np.testing.assert_allclose(sol.states, qp.rollout(x0, sol.u), atol=1e-12)


@pytest.mark.parametrize("ego", [
    [0.0, 12.0, 0.0, 1.0, 0.0],      # beside the NV, in its lane
    [3.0, 12.0, 0.0, 0.9, 0.3],      # just ahead, already mostly in the lane
    [-2.0, 12.0, 0.0, 1.0, 0.0],     # just behind
])
def test_ego_inside_ellipse_is_soft_or_fallback(ego):
    qp = make()
    sol = qp.solve([0.0, 12.0, 0.0], 0.0, ego)
    assert sol.status in (STATUS_SOFT_KEEPOUT, STATUS_FALLBACK), sol.detail
    assert np.isfinite(sol.u0)
    assert sol.keepout_active
    check_admissible(sol)


def test_multi_start_keeps_the_better_side():
    """Ego beside the NV: each side is a local optimum of the softened problem; the returned
    plan is no worse than a single start from either side."""
    ego = [0.0, 12.0, 0.0, 1.0, 0.0]
    x0 = [0.0, 12.0, 0.0]
    both = make((0.0, 0.5, 0.5)).solve(x0, 0.0, ego)
    total = lambda s: s.cost + 1e4 * np.sum(np.maximum(0.0, 1.0 - make().ellipse_values(
        s.states[1:, 0], ego)))
    for guess in (np.full(3, -5.0), np.full(3, 3.0), np.zeros(3)):
        one = make((0.0, 0.5, 0.5), multi_start=False).solve(x0, 0.0, ego, u_guess=guess)
        if one.status == STATUS_SOFT_KEEPOUT:
            assert total(both) <= total(one) + 1e-6


@pytest.mark.parametrize("x0, ego", [
    ([np.nan, 12.0, 0.0], FAR_EGO),
    ([0.0, 12.0, 0.0], [np.nan, 12.0, 0.0, 0.0, 0.0]),
    ([0.0, np.inf, 0.0], FAR_EGO),
    ([0.0, 12.0], FAR_EGO),
])
def test_bad_input_falls_back(x0, ego):
    sol = make().solve(x0, 0.0, ego)
    assert sol.status == STATUS_FALLBACK
    assert np.isfinite(sol.u0)
    assert sol.detail.startswith("fallback")


def test_fallback_brakes_when_ego_ahead_and_close():
    qp = make()
    sol = qp._fallback(np.array([0.0, 12.0, 0.0]), np.array([3.0, 12.0, 0.0, 1.0, 0.0]),
                       0.0, "test")
    assert sol.u0 == pytest.approx(VEH.u_min_m_s2)
    sol = qp._fallback(np.array([0.0, 12.0, 0.0]), FAR_EGO, 0.0, "test")
    assert sol.u0 == 0.0


# --------------------------------------------------------------------------- warm start
@pytest.mark.parametrize("ego", [FAR_EGO, CUT_IN_EGO])
@pytest.mark.parametrize("multi_start", [True, False])
def test_warm_start_reaches_cold_optimum(ego, multi_start):
    x0 = np.array([0.0, 12.0, 0.0])
    warm = make(multi_start=multi_start)
    first = warm.solve(x0, 0.0, ego)
    x1 = first.states[1]
    ego1 = np.asarray(ego) + np.array([ego[1], 0, 0, ego[4], 0]) * 0.4  # ego as projected
    second = warm.solve(x1, 0.4, ego1)                       # default: shifted previous plan
    cold = make(multi_start=multi_start).solve(x1, 0.4, ego1, u_guess=np.zeros(3))
    assert second.status == cold.status == STATUS_OPTIMAL
    np.testing.assert_allclose(second.u, cold.u, atol=1e-5)


# --------------------------------------------------------------------------- LeafSystem
def test_controller_ports_and_feedthrough():
    ctrl = NvQcqpController.from_scenario(Scenario())
    assert ctrl.num_input_ports() == 2 and ctrl.num_output_ports() == 3
    assert ctrl.GetOutputPort("nv_nature").size() == 6   # the nature it drives with now
    assert ctrl.GetInputPort("nv_state").size() == 3
    assert ctrl.GetInputPort("ego_state").size() == 5
    assert ctrl.GetOutputPort("u").size() == 1
    assert ctrl.GetOutputPort("nv_status").size() == 3
    assert not ctrl.HasAnyDirectFeedthrough()
    for i in range(2):
        for o in range(2):
            assert not ctrl.HasDirectFeedthrough(i, o)
    assert (NV_STATUS_OPTIMAL, NV_STATUS_SOFT_KEEPOUT, NV_STATUS_FALLBACK) == (0, 1, 2)


@pytest.mark.parametrize("ego", [FAR_EGO, CUT_IN_EGO])
def test_controller_holds_first_control_of_direct_solve(ego):
    scenario = Scenario().replace(nv_mpc={"q": (0.0, 0.5, 0.5), "ellipse_a_m": 9.0})
    ctrl = NvQcqpController.from_scenario(scenario)
    ctx = ctrl.CreateDefaultContext()
    x_nv = np.array([7.0, 10.0, 0.5])
    ego = np.asarray(ego) + np.array([7.0, 0, 0, 0, 0])
    ctrl.GetInputPort("nv_state").FixValue(ctx, x_nv)
    ctrl.GetInputPort("ego_state").FixValue(ctx, ego)
    assert ctrl.GetOutputPort("u").Eval(ctx)[0] == 0.0      # before the first update
    direct = NvQcqp(scenario.vehicle, scenario.nv_mpc, scenario.nvs[0].v_ref, s_ref0=x_nv[0],
                    nv_lane=scenario.road.nv_lane, q=scenario.nvs[0].q)
    sim = Simulator(ctrl, ctx)
    dt = scenario.dt_s
    sim.AdvanceTo(0.5 * dt)
    first = direct.solve(x_nv, 0.0, ego)
    assert ctrl.GetOutputPort("u").Eval(ctx)[0] == pytest.approx(first.u0, abs=1e-9)
    status = ctrl.GetOutputPort("nv_status").Eval(ctx)
    assert status[0] == NV_STATUS_OPTIMAL and status[1] > 0.0
    assert status[2] == float(first.keepout_active)
    sim.AdvanceTo(0.9 * dt)                                  # held between updates
    assert ctrl.GetOutputPort("u").Eval(ctx)[0] == pytest.approx(first.u0, abs=1e-9)
    sim.AdvanceTo(1.5 * dt)                                  # second update, same inputs
    second = direct.solve(x_nv, dt, ego)
    assert ctrl.GetOutputPort("u").Eval(ctx)[0] == pytest.approx(second.u0, abs=1e-6)


def test_controller_nan_input_reports_fallback():
    ctrl = NvQcqpController.from_scenario(Scenario())
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("nv_state").FixValue(ctx, [np.nan, 12.0, 0.0])
    ctrl.GetInputPort("ego_state").FixValue(ctx, FAR_EGO)
    Simulator(ctrl, ctx).AdvanceTo(0.1)
    assert ctrl.GetOutputPort("nv_status").Eval(ctx)[0] == NV_STATUS_FALLBACK
    assert np.isfinite(ctrl.GetOutputPort("u").Eval(ctx)[0])


# ----------------------------------------------------------------------
# The NV's QCQP following a leader NV (K NVs): K = 1 unchanged, the plan's next state can stop
# behind a leader braking at its limit (else the safe stop), the LeafSystem's port.

FAR_EGO_L = np.array([-1e4, 0.0, 0.0, -10.0, 0.0])
NEAR_EGO = np.array([13.0, 12.0, 0.0, 0.9, 0.1])  # entering the NV's lane ahead of it


def make_follower(leader, q=(0.0, 1.0, 0.0)):
    return NvQcqp(VEH, NvMpcParams(), 16.0, 0.0, 1, q=q, leader=leader)


@pytest.mark.parametrize("q", [(0.0, 1.0, 0.0), (0.0, 0.5, 0.5), (1 / 3, 1 / 3, 1 / 3)])
@pytest.mark.parametrize("ego", [FAR_EGO_L, NEAR_EGO])
def test_far_leader_changes_nothing(q, ego):
    """A leader far ahead leaves the rows slack: the same plan as the paper's NV (K = 1)."""
    x0 = np.array([0.0, 12.0, 0.5])
    plain = make_follower(False, q).solve(x0, 0.0, ego)
    led = make_follower(True, q).solve(x0, 0.0, ego, leader_state0=[200.0, 12.0, 0.0])
    assert plain.status == led.status == STATUS_OPTIMAL
    np.testing.assert_allclose(led.u, plain.u, atol=1e-6)


def test_without_leader_state_no_rows():
    x0 = np.array([0.0, 12.0, 0.0])
    plain = make_follower(False).solve(x0, 0.0, FAR_EGO_L)
    for lead in (None, [np.nan, 12.0, 0.0]):
        sol = make_follower(True).solve(x0, 0.0, FAR_EGO_L, leader_state0=lead)
        np.testing.assert_allclose(sol.u, plain.u, atol=1e-6)


@pytest.mark.parametrize("lead", [[20.0, 10.0, 0.0], [25.0, 10.0, -2.0]])
def test_close_leader_is_followed(lead):
    """The NV wants 16 m/s; its leader drives 10 m/s (or brakes) ahead: the plan's next state
    can still stop behind the leader braking at u_min (the exact condition (I)), the rows hold,
    and they bind (the free plan would break (I))."""
    q = make_follower(True)
    x0 = np.array([0.0, 14.0, 0.0])
    assert follow_margin(x0, lead, VEH, 0.4, q.follow_spacing_m) >= 0  # a safe start
    free = make_follower(False).solve(x0, 0.0, FAR_EGO_L)
    sol = q.solve(x0, 0.0, FAR_EGO_L, leader_state0=lead)
    assert sol.status == STATUS_OPTIMAL
    assert q.follow_violation(sol.states) <= 1e-5
    assert q.follow_margin(sol.states) >= 0.0
    assert q.follow_margin(free.states) < -1.0       # the rows did something


def test_too_close_a_start_gets_the_safe_stop():
    """Too close to stop behind a braking leader: the safe stop (u_min here), status fallback,
    never an infeasible problem; with the spacing rows alone (follow_safe off) it is optimal and
    brakes far less."""
    q = make_follower(True)
    sol = q.solve([0.0, 14.0, 0.0], 0.0, FAR_EGO_L, leader_state0=[11.0, 10.0, 0.0])
    assert sol.status == STATUS_FALLBACK and "follow stop" in sol.detail
    np.testing.assert_allclose(sol.u, VEH.u_min_m_s2, atol=1e-9)
    old = NvQcqp(VEH, NvMpcParams(follow_safe=False), 16.0, 0.0, 1, q=(0.0, 1.0, 0.0),
                 leader=True)
    sol = old.solve([0.0, 14.0, 0.0], 0.0, FAR_EGO_L, leader_state0=[20.0, 10.0, 0.0])
    assert sol.status == STATUS_OPTIMAL and sol.u[0] > -1.0


def test_safe_start_stays_safe_against_any_leader():
    """(I) by induction: from safe starts, a follower (wants 20 m/s) behind a leader that
    brakes, accelerates or stops at random keeps (I) at every sample and its body never
    reaches the leader's (the exact flow on a 0.05 s grid)."""
    rng = np.random.default_rng(3)
    q = NvQcqp(VEH, NvMpcParams(), 20.0, 0.0, 1, q=(0.0, 1.0, 0.0), leader=True)
    sp, dt = q.follow_spacing_m, 0.4
    for _ in range(2):
        while True:  # draw safe starts only
            xf = np.array([0.0, rng.uniform(8, 20), 0.0])
            xl = np.array([rng.uniform(25, 40), rng.uniform(4, 16), 0.0])
            if follow_margin(xf, xl, VEH, dt, sp) >= 0:
                break
        for k in range(10):
            ul = float(rng.choice([VEH.u_min_m_s2, -2.0, 1.0]))
            ul = max(ul, stop_command(max(xl[1], 0), xl[2], VEH, dt)) if ul < 0 else ul
            uf = q.solve(xf, k * dt, FAR_EGO_L, leader_state0=xl).u0
            ts = np.linspace(0, dt, 9)
            sf = propagate(*xf, uf, ts, VEH.tau_s)
            sl = propagate(*xl, ul, ts, VEH.tau_s)
            assert np.min(sl[0] - sf[0]) > VEH.length_m
            xf = np.array([z[-1] for z in sf])
            xl = np.array([z[-1] for z in sl])
            assert follow_margin(xf, xl, VEH, dt, sp) >= -1e-6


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
    far = b.AddSystem(ConstantVectorSource(FAR_EGO_L))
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


@pytest.mark.parametrize("seed,n,ego_lo,ego_hi,need", [
    # mostly free of the keep-out: the keep-out-free QP answers
    (3, 40, (-15, 8, 0.0, -0.2, 0.0), (15, 16, 0.0, 1.0, 0.5), {"free": 10, "snopt": 1}),
    # the ego beside the NV: every side proven infeasible, or the softened problem
    (5, 120, (-14, 6, 0.0, 0.3, -0.3), (14, 18, 0.0, 1.0, 0.5),
     {"proven infeasible": 40, "snopt": 5}),
    # the ego a little ahead in the NV's lane: the side behind it binds
    (7, 60, (9, 6, 0.0, 0.5, -0.1), (16, 16, 0.0, 1.0, 0.1), {"sides": 3, "free": 10})])
def test_exact_qps_match_snopt(seed, n, ego_lo, ego_hi, need):
    """qp_first against SNOPT alone (qp_first=False) on random calls, half of them followers.
    The keep-out-free QP's optimum, where it keeps out of the ellipse, and the best exact QP
    over one side of the ellipse per relevant step, where the keep-out binds, are SNOPT's
    multi-start answer to its tolerances (same status, plans within 1e-5, cost no higher than
    SNOPT's NV cost plus its tolerance); a hard problem whose every side is proven infeasible
    goes straight to the softened problem, whose SNOPT solves are the same; so are the calls
    the exact paths leave to SNOPT.  No solve ends in an exception."""
    rng = np.random.default_rng(seed)
    kinds = collections.Counter()
    for k in range(n):
        leader = k % 2 == 1
        kw = dict(q=Q_CASES[k % len(Q_CASES)], v_ref=float(rng.uniform(8, 16)), leader=leader)
        fast, slow = make(qp_first=True, **kw), make(qp_first=False, **kw)
        x0 = np.array([0.0, rng.uniform(6, 16), rng.uniform(-2, 1.5)])
        ego = rng.uniform(ego_lo, ego_hi)
        lead = np.array([rng.uniform(12, 30), rng.uniform(6, 16), 0.0]) if leader else None
        a = fast.solve(x0, 0.0, ego, leader_state0=lead)
        b = slow.solve(x0, 0.0, ego, leader_state0=lead)
        assert "exception" not in a.detail
        assert a.status == b.status, (k, a.detail, b.detail)
        if "best 'qp'" in a.detail:
            kind = "sides" if a.keepout_active else "free"
            assert a.solver == "DAQP" and a.cost <= b.cost + 1e-6
            assert np.max(np.abs(a.u - b.u)) < 1e-5
        else:
            kind = "proven infeasible" if "proven infeasible" in a.detail else "snopt"
            assert b.status != "optimal" or kind == "snopt"
            assert np.max(np.abs(a.u - b.u)) < 1e-9   # the same SNOPT solves
        kinds[kind] += 1
    assert all(kinds[k] >= v for k, v in need.items()), kinds


@pytest.mark.parametrize("x0,ego,lead,q,v_ref", [
    ([0.0, 14.79744347, 0.30678618], [11.94765864, 17.70085459, 0.0, 0.63206649, -0.07506065],
     [20.38898625, 10.61235654, 0.0], (0.0, 0.5, 0.5), 13.310716948120232),
    ([0.0, 13.23990279, 0.34503283], [-8.36300965, 6.51902001, 0.0, 0.31792405, -0.27906124],
     [22.19755017, 7.80787299, 0.0], (0.0, 1.0, 0.0), 11.661178881756545),
    ([0.0, 12.1513784, -1.69899006], [-9.75474811, 11.21991974, 0.0, 0.64970691, -0.22065594],
     [19.594403, 6.41235629, 0.0], (1.0, 0.0, 0.0), 12.48193413510436)])
def test_a_followers_soft_rows_are_not_part_of_an_infeasibility_proof(x0, ego, lead, q, v_ref):
    """Followers whose follow rows, held hard, leave no side of the keep-out: the program keeps
    them soft (phi), so its hard problem is feasible and SNOPT solves it; the exact path must
    not call it infeasible."""
    kw = dict(q=q, v_ref=v_ref, leader=True)
    a = make(qp_first=True, **kw).solve(np.array(x0), 0.0, np.array(ego),
                                         leader_state0=np.array(lead))
    b = make(qp_first=False, **kw).solve(np.array(x0), 0.0, np.array(ego),
                                          leader_state0=np.array(lead))
    assert b.status == "optimal" and a.status == "optimal", (a.detail, b.detail)
    assert np.max(np.abs(a.u - b.u)) < 1e-9   # the same SNOPT solves


def test_side_choice_is_left_to_snopt_beyond_max_side_steps():
    """A long horizon with the ego beside the NV throughout: 2^T side choices would be too
    many, so the exact path declines and SNOPT's multi-start answers."""
    from aimpc_drake.formulations import nv_qcqp

    T = nv_qcqp.MAX_SIDE_STEPS + 2
    nv = NvQcqp(VEH, NvMpcParams(T=T), 12.0, 0.0, 1, q=(0.0, 1.0, 0.0))
    x0, ego = np.array([0.0, 12.0, 0.0]), np.array([6.0, 12.0, 0.0, 0.9, 0.0])
    assert nv._sides_attempt(x0, 0.0, ego, 0.0) is None
    sol = nv.solve(x0, 0.0, ego)
    assert sol.solver != "DAQP" and sol.status in ("optimal", "soft_keepout")
    short = NvQcqp(VEH, NvMpcParams(T=nv_qcqp.MAX_SIDE_STEPS), 12.0, 0.0, 1, q=(0.0, 1.0, 0.0))
    assert short._sides_attempt(x0, 0.0, ego, 0.0) is not None
